// Synthetic batches: configuration checks, determinism, LDR photos, orientation transforms.
#include "flashmat/synth/synth.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <utility>

#include "flashmat/base/error.h"
#include "flashmat/maps/map_io.h"
#include "flashmat/render/render.h"

namespace flashmat {
namespace {

class SynthTest : public ::testing::Test {
 protected:
  void SetUp() override { at::set_num_threads(2); }
};

SynthConfig small_config() {
  SynthConfig c;
  c.size = 64;
  return c;
}

ErrorCode code_of(const SynthConfig& c) {
  try {
    c.validate();
  } catch (const Error& e) {
    return e.code();
  }
  return ErrorCode::kUnsupported;  // "did not throw"
}

TEST_F(SynthTest, ValidateRejectsBadConfigurations) {
  EXPECT_NO_THROW(small_config().validate());
  SynthConfig c = small_config();
  c.size = 4;
  EXPECT_EQ(code_of(c), ErrorCode::kInvalidArgument);
  c = small_config();
  c.classes = {"wood", "unobtainium"};
  EXPECT_EQ(code_of(c), ErrorCode::kInvalidArgument);
  c = small_config();
  c.mix_probability = 1.5;
  EXPECT_EQ(code_of(c), ErrorCode::kInvalidArgument);
  c = small_config();
  c.camera.jpeg_quality_min = 90;
  c.camera.jpeg_quality_max = 80;
  EXPECT_EQ(code_of(c), ErrorCode::kInvalidArgument);
  c = small_config();
  c.device = "toaster";
  EXPECT_EQ(code_of(c), ErrorCode::kInvalidArgument);
  EXPECT_THROW(Synthesizer{c}, Error);
}

TEST_F(SynthTest, SameSeedSameBatchDifferentSeedDifferent) {
  Synthesizer s(small_config());
  at::Generator a = make_cpu_generator(3), b = make_cpu_generator(3), c = make_cpu_generator(4);
  SynthesisBatch x = s.next(5, a), y = s.next(5, b), z = s.next(5, c);
  EXPECT_TRUE(at::equal(x.photo, y.photo));
  EXPECT_TRUE(at::equal(x.maps.normal, y.maps.normal));
  EXPECT_TRUE(at::equal(x.maps.diffuse, y.maps.diffuse));
  EXPECT_TRUE(at::equal(x.class_ids, y.class_ids));
  EXPECT_FALSE(at::equal(x.photo, z.photo));
}

TEST_F(SynthTest, PhotosAreLdrAndQuantisedToEightBitSrgb) {
  Synthesizer s(small_config());
  at::Generator gen = make_cpu_generator(9);
  SynthesisBatch batch = s.next(6, gen);
  ASSERT_EQ(batch.photo.sizes(), at::IntArrayRef({6, 3, 64, 64}));
  EXPECT_NO_THROW(batch.maps.check());
  EXPECT_EQ(batch.maps.batch(), 6);
  EXPECT_GE(batch.photo.min().item<double>(), 0.0);
  EXPECT_LE(batch.photo.max().item<double>(), 1.0);
  at::Tensor codes = linear_to_srgb(batch.photo) * 255.0;
  EXPECT_LT((codes - codes.round()).abs().max().item<double>(), 2e-3);
  EXPECT_GT(batch.photo.mean().item<double>(), 0.005);  // not black
  at::Tensor len = batch.maps.normal.square().sum(1).sqrt();
  EXPECT_LT((len - 1).abs().max().item<double>(), 1e-4);
}

TEST_F(SynthTest, ClassIdsComeFromTheConfiguredClasses) {
  SynthConfig c = small_config();
  c.classes = {"wood", "metal"};
  Synthesizer s(c);
  at::Generator gen = make_cpu_generator(2);
  SynthesisBatch batch = s.next(8, gen);
  ASSERT_EQ(batch.class_ids.numel(), 8);
  for (int64_t i = 0; i < 8; ++i) {
    const int64_t id = batch.class_ids[i].item<int64_t>();
    EXPECT_TRUE(id == material_class_id("wood") || id == material_class_id("metal")) << id;
  }
}

TEST_F(SynthTest, JpegChangesThePhotoButNotTheMaps) {
  SynthConfig plain = small_config(), jpeg = small_config();
  jpeg.camera.jpeg_probability = 1.0;
  jpeg.camera.jpeg_quality_min = jpeg.camera.jpeg_quality_max = 60;
  at::Generator a = make_cpu_generator(5), b = make_cpu_generator(5);
  SynthesisBatch x = Synthesizer(plain).next(3, a), y = Synthesizer(jpeg).next(3, b);
  EXPECT_TRUE(at::equal(x.maps.diffuse, y.maps.diffuse));
  const double diff = (x.photo - y.photo).abs().mean().item<double>();
  EXPECT_GT(diff, 1e-4);
  EXPECT_LT(diff, 0.08);  // quality 60 on 64 px of strong relief: visible, not a different photo
  at::Tensor codes = linear_to_srgb(y.photo) * 255.0;
  EXPECT_LT((codes - codes.round()).abs().max().item<double>(), 2e-3);
}

// Every camera effect off: a test turns on the one it studies.
CameraEffects ideal_camera() {
  CameraEffects ideal;
  ideal.max_flash_offset = 0;
  ideal.exposure_stops = 0;
  ideal.white_balance = 0;
  ideal.shot_noise_max = ideal.read_noise_max = 0;
  ideal.auto_exposure = 0;
  ideal.highlight_rolloff_probability = 0;
  ideal.sharpen_probability = 0;
  ideal.quantize = false;
  ideal.jpeg_probability = 0;
  ideal.flash_falloff_max = 0;
  return ideal;
}

TEST_F(SynthTest, SharpeningRingsAtEdgesAndLeavesFlatAreas) {
  CameraEffects sharp = ideal_camera();
  sharp.sharpen_probability = 1;
  // Left half dark, right half bright: a step the unsharp mask overshoots on both sides.
  Svbrdf step = constant_svbrdf(1, 32, 32, 0.1, 1.0, 0.0);
  step.diffuse.narrow(3, 16, 16).fill_(0.6);
  at::Generator a = make_cpu_generator(3), b = make_cpu_generator(3);
  at::Tensor plain = simulate_flash_photo(step, ideal_camera(), a);
  at::Tensor x = simulate_flash_photo(step, sharp, b);
  // Far from the edge nothing changes (up to the flash fall-off's own gentle curvature).
  EXPECT_TRUE(at::allclose(x.narrow(3, 2, 10), plain.narrow(3, 2, 10), 0.02, 1e-3));
  // At the edge: darker on the dark side, brighter on the bright side.
  EXPECT_LT(x[0][1][16][15].item<double>(), plain[0][1][16][15].item<double>() - 1e-3);
  EXPECT_GT(x[0][1][16][16].item<double>(), plain[0][1][16][16].item<double>() + 1e-3);
}

TEST_F(SynthTest, IdealCameraRecordsTheFlashRendering) {
  const CameraEffects ideal = ideal_camera();
  Svbrdf grey = constant_svbrdf(1, 32, 32, 0.5, 1.0, 0.0);
  at::Generator gen = make_cpu_generator(1);
  at::Tensor photo = simulate_flash_photo(grey, ideal, gen);
  EXPECT_TRUE(at::allclose(photo, render_flash(grey).clamp(0, 1), 1e-5, 1e-6));
  EXPECT_NEAR(photo.max().item<double>(), 0.5, 0.01);  // Lambertian 0.5 under the flash
}

TEST_F(SynthTest, MeteringBrightensDarkMaterialsAndDarkensBrightOnes) {
  const CameraEffects fixed = ideal_camera();
  CameraEffects metered = ideal_camera();
  metered.auto_exposure = 1;  // the strength is drawn in [0, 1] per photo
  Svbrdf dark = constant_svbrdf(1, 32, 32, 0.03, 0.8, 0.04);
  Svbrdf bright = constant_svbrdf(1, 32, 32, 0.7, 0.8, 0.04);
  Svbrdf grey = constant_svbrdf(1, 32, 32, 0.18, 0.6, 0.04);
  Svbrdf black = constant_svbrdf(1, 32, 32, 0.004, 0.8, 0.04);
  for (uint64_t seed : {1, 2, 3}) {
    SCOPED_TRACE(seed);
    auto photo = [&](const Svbrdf& m, const CameraEffects& fx) {
      at::Generator gen = make_cpu_generator(seed);
      return simulate_flash_photo(m, fx, gen).mean().item<double>();
    };
    EXPECT_GE(photo(dark, metered), photo(dark, fixed));
    EXPECT_LE(photo(bright, metered), photo(bright, fixed));
    // Mid-grey is what metering aims at: left (nearly) alone.
    EXPECT_NEAR(photo(grey, metered), photo(grey, fixed), 0.01 * photo(grey, fixed));
    // Bounded: never more than the gain limit of 8, also where full metering would need 45.
    EXPECT_LE(photo(dark, metered), 8.0 * photo(dark, fixed) + 1e-6);
    EXPECT_LE(photo(black, metered), 8.0 * photo(black, fixed) + 1e-6);
  }
  // Across a batch the spread of photo means shrinks.
  at::Generator a = make_cpu_generator(7), b = make_cpu_generator(7);
  SynthConfig cf = small_config(), cm = small_config();
  cf.camera.auto_exposure = 0;
  cm.camera.auto_exposure = 1;
  at::Tensor mf = Synthesizer(cf).next(16, a).photo.mean({1, 2, 3}).log();
  at::Tensor mm = Synthesizer(cm).next(16, b).photo.mean({1, 2, 3}).log();
  EXPECT_LT(mm.std().item<double>(), mf.std().item<double>());
}

// Version 7 meters the photo as recorded (clipped), and applies a metering boost only to
// photos darker than the reference, widening its bound; version 6 metered the unclipped photo
// and applied a boost to every boosted photo within the bound.
TEST_F(SynthTest, Version7MetersTheRecordedPhotoAndBoostsOnlyDarkOnes) {
  const CameraEffects fixed = ideal_camera();
  CameraEffects v6 = ideal_camera();
  v6.auto_exposure = 1;
  CameraEffects v7 = v6;
  v7.meter_recorded = true;
  const Svbrdf black = constant_svbrdf(1, 32, 32, 0.004, 0.8, 0.04);
  const Svbrdf bright = constant_svbrdf(1, 32, 32, 0.7, 0.8, 0.04);
  const Svbrdf matte = constant_svbrdf(1, 32, 32, 0.1, 1.0, 0.0);     // never clips
  const Svbrdf glossy = constant_svbrdf(1, 32, 32, 0.02, 0.1, 0.04);  // its highlight clips
  const at::Tensor two = at::full({1}, 2.0f);
  double widest = 0, longer = 0;
  for (uint64_t seed = 1; seed <= 8; ++seed) {
    SCOPED_TRACE(seed);
    auto photo = [&](const Svbrdf& m, const CameraEffects& fx, const at::Tensor& boost) {
      at::Generator gen = make_cpu_generator(seed);
      return simulate_flash_photo(m, fx, gen, boost).mean().item<double>();
    };
    // Without clipping both meter alike (to the bisection's precision); a clipped highlight
    // records less than it receives, so version 7 exposes that photo longer.
    EXPECT_NEAR(photo(matte, v7, {}), photo(matte, v6, {}), 1e-3 * photo(matte, v6, {}));
    EXPECT_GE(photo(glossy, v7, {}), photo(glossy, v6, {}) * (1 - 1e-3));
    longer = std::max(longer, photo(glossy, v7, {}) / photo(glossy, v6, {}));
    // A bright photo is metered as drawn by version 7 whatever its boost, darker by version 6.
    EXPECT_DOUBLE_EQ(photo(bright, v7, two), photo(bright, v7, {}));
    EXPECT_LE(photo(bright, v6, two), photo(bright, v6, {}));
    // A near-black one: at least as bright as version 6 meters it, within 6 stops (8^2).
    const double dark = photo(black, v7, two), base = photo(black, fixed, {});
    EXPECT_GE(dark, photo(black, v6, two) * (1 - 1e-3));
    EXPECT_LE(photo(black, v6, two), 8.0 * base + 1e-6);
    EXPECT_LE(dark, 64.0 * base * (1 + 1e-3));
    widest = std::max(widest, dark / base);
  }
  EXPECT_GT(longer, 1.05);
  EXPECT_GT(widest, 8.5);  // beyond version 6's bound for some draws
}

TEST_F(SynthTest, HighlightRolloffCompressesOnlyAboveItsKnee) {
  const CameraEffects clip = ideal_camera();
  CameraEffects roll = ideal_camera();
  roll.highlight_rolloff_probability = 1;
  // A glossy plane: its highlight goes far above 1, its edges stay dark.
  Svbrdf glossy = constant_svbrdf(1, 64, 64, 0.05, 0.2, 0.04);
  at::Generator a = make_cpu_generator(2), b = make_cpu_generator(2);
  at::Tensor x = simulate_flash_photo(glossy, clip, a), y = simulate_flash_photo(glossy, roll, b);
  at::Tensor raw = render_flash(glossy);
  ASSERT_GT(raw.max().item<double>(), 1.5);
  EXPECT_LE(y.max().item<double>(), 1.0);
  // Below 0.4 (the lowest knee) nothing changes; above it the roll-off never brightens.
  at::Tensor dark = raw < 0.4;
  EXPECT_TRUE(at::allclose(y.masked_select(dark), x.masked_select(dark), 1e-6, 1e-7));
  EXPECT_TRUE((y <= x + 1e-6).all().item<bool>());
  // It is monotone: brighter rendering, brighter photo.
  at::Tensor order = raw.flatten().argsort();
  at::Tensor sorted = y.flatten().index_select(0, order);
  EXPECT_TRUE((sorted.diff() >= -1e-6).all().item<bool>());
  // Fewer pure-white pixels than a hard clip: the highlight's shape survives, compressed.
  EXPECT_LT((y >= 0.999).sum().item<int64_t>(), (x >= 0.999).sum().item<int64_t>());
}

TEST_F(SynthTest, FlashFalloffDarkensTowardsTheEdgesByACosinePower) {
  CameraEffects beam = ideal_camera();
  beam.flash_falloff_max = 4;
  Svbrdf grey = constant_svbrdf(1, 32, 32, 0.3, 0.8, 0.04);
  // Each pixel's cos(theta) off the optical axis: the plane is 2 units wide at the camera's
  // distance.
  const double d = FlashGeometry().camera_distance();
  at::Tensor c = (at::arange(32, at::kFloat) * 2 + 1) / 32.0 - 1;
  at::Tensor log_cos =
      -0.5 * (1 + (c.view({32, 1}).square() + c.view({1, 32}).square()) / (d * d)).log();
  std::vector<double> powers;
  for (uint64_t seed : {1, 2, 3, 4}) {
    SCOPED_TRACE(seed);
    at::Generator a = make_cpu_generator(seed), b = make_cpu_generator(seed);
    at::Tensor plain = simulate_flash_photo(grey, ideal_camera(), a);
    at::Tensor x = simulate_flash_photo(grey, beam, b);
    // The ratio to the bare point light is one power k of cos(theta) everywhere.
    at::Tensor k = (x / plain).log()[0][1] / log_cos;
    const double mean = k.mean().item<double>();
    EXPECT_LT((k - mean).abs().max().item<double>(), 1e-2);
    EXPECT_GE(mean, -1e-3);
    EXPECT_LE(mean, 4 + 1e-3);
    powers.push_back(mean);
  }
  EXPECT_GT(*std::max_element(powers.begin(), powers.end()) -
                *std::min_element(powers.begin(), powers.end()),
            0.5);  // drawn per photo
  EXPECT_EQ(SynthConfig::for_version(11).camera.flash_falloff_max, 0.0);
  EXPECT_EQ(SynthConfig::for_version(12).camera.flash_falloff_max, 4.0);
  SynthConfig bad = small_config();
  bad.camera.flash_falloff_max = 9;
  EXPECT_EQ(code_of(bad), ErrorCode::kInvalidArgument);
}

TEST_F(SynthTest, SceneWhiteBalanceTintsTheLightAgainstTheMaterial) {
  CameraEffects scene = ideal_camera();
  scene.scene_white_balance_max = 1;
  // A blue material and a grey one, 8 photos each: the same draws with and without the scene
  // white balance, so the photos' ratio is each photo's gains.
  Svbrdf blue = constant_svbrdf(8, 32, 32, 0.1, 0.8, 0.04), grey = blue;
  blue.diffuse =
      at::tensor({0.05f, 0.15f, 0.4f}).view({1, 3, 1, 1}).expand({8, 3, 32, 32}).contiguous();
  for (const bool coloured : {true, false}) {
    SCOPED_TRACE(coloured);
    const Svbrdf& maps = coloured ? blue : grey;
    at::Generator a = make_cpu_generator(4), b = make_cpu_generator(4);
    at::Tensor plain = simulate_flash_photo(maps, ideal_camera(), a);
    at::Tensor x = simulate_flash_photo(maps, scene, b);
    at::Tensor log_gain = (x / plain).log().mean({2, 3});  // [8, 3], constant over the photo
    EXPECT_LT(((x / plain).log() - log_gain.view({8, 3, 1, 1})).abs().max().item<double>(), 1e-4);
    EXPECT_LT(log_gain.mean(1).abs().max().item<double>(), 1e-4);  // no exposure change
    if (!coloured) {
      EXPECT_LT(log_gain.abs().max().item<double>(), 1e-4);  // a grey world is left alone
      continue;
    }
    // The light turns warm on the blue material, by a strength drawn per photo, within range.
    at::Tensor warmth = log_gain.select(1, 0) - log_gain.select(1, 2);
    EXPECT_TRUE((warmth >= 0).all().item<bool>());
    EXPECT_GT(warmth.max().item<double>(), 0.5);
    EXPECT_GT(warmth.max().item<double>() - warmth.min().item<double>(), 0.2);
    EXPECT_LE(log_gain.abs().max().item<double>(), 2 * kSceneWhiteBalanceMaxLog + 1e-4);
  }
  // Which versions draw it: OlderGeneratorVersionsDrawTheirOwnSettings.
  SynthConfig bad = small_config();
  bad.camera.scene_white_balance_max = 1.5;
  EXPECT_EQ(code_of(bad), ErrorCode::kInvalidArgument);
}

TEST_F(SynthTest, ClassWeightsSetHowOftenAClassIsDrawn) {
  SynthConfig c = small_config();
  c.size = 16;
  c.mix_probability = 0;
  c.gloss_probability = 0;
  c.classes = {"wood", "metal"};
  c.class_weights = {{"metal", 0.25}};
  Synthesizer s(c);
  at::Generator gen = make_cpu_generator(11);
  int64_t metal = 0, total = 0;
  for (int i = 0; i < 25; ++i) {
    at::Tensor ids = s.next(8, gen).class_ids;
    metal += (ids == material_class_id("metal")).sum().item<int64_t>();
    total += ids.numel();
  }
  const double share = double(metal) / double(total);  // expected 0.2 of 200 draws
  EXPECT_GT(share, 0.1);
  EXPECT_LT(share, 0.3);
  c.class_weights = {{"metal", 0}};
  at::Tensor ids = Synthesizer(c).next(16, gen).class_ids;
  EXPECT_EQ((ids == material_class_id("metal")).sum().item<int64_t>(), 0);
  // The default mix keeps metals rare.
  EXPECT_LT(SynthConfig{}.class_weights.at("metal"), 1.0);
  c.class_weights = {{"unobtainium", 1}};
  EXPECT_EQ(code_of(c), ErrorCode::kInvalidArgument);
  c.class_weights = {{"wood", -1}};
  EXPECT_EQ(code_of(c), ErrorCode::kInvalidArgument);
  c.class_weights = {{"wood", 0}, {"metal", 0}};
  EXPECT_THROW(Synthesizer{c}, Error);  // nothing left to draw
  c = small_config();
  c.gloss_probability = -0.1;
  EXPECT_EQ(code_of(c), ErrorCode::kInvalidArgument);
  c = small_config();
  c.gloss_black_share = 1.5;
  EXPECT_EQ(code_of(c), ErrorCode::kInvalidArgument);
  c = small_config();
  c.camera.auto_exposure = 2;
  EXPECT_EQ(code_of(c), ErrorCode::kInvalidArgument);
}

TEST_F(SynthTest, GlossyFinishesAreLowRoughnessDielectricsAndSkipMetalsAndFabrics) {
  SynthConfig matte = small_config(), glossy = small_config();
  for (SynthConfig* c : {&matte, &glossy}) {
    c->mix_probability = 0;
    c->classes = {"wood", "leather", "stone"};
    c->gloss_dark_share = 1;
    c->gloss_black_share = 0;
  }
  matte.gloss_probability = 0;
  glossy.gloss_probability = 1;
  at::Generator a = make_cpu_generator(4), b = make_cpu_generator(4);
  SynthesisBatch m = Synthesizer(matte).next(8, a), g = Synthesizer(glossy).next(8, b);
  at::Tensor rough = g.maps.roughness.mean({1, 2, 3});
  EXPECT_LT(rough.max().item<double>(), 0.6);
  EXPECT_LT(at::median(rough).item<double>(), 0.3);
  EXPECT_GE(g.maps.roughness.min().item<double>(), 0.02 - 1e-6);
  // Darkened: each sample's diffuse is 0.1-0.5 of the same draw's matte diffuse (same stream).
  at::Tensor ratio = g.maps.diffuse.mean({1, 2, 3}) / m.maps.diffuse.mean({1, 2, 3});
  EXPECT_GT(ratio.min().item<double>(), 0.1 - 1e-3);
  EXPECT_LT(ratio.max().item<double>(), 0.5 + 1e-3);
  // Still dielectrics: grey specular near 0.04.
  at::Tensor spec = g.maps.specular.mean({1, 2, 3});
  EXPECT_GT(spec.min().item<double>(), 0.02);
  EXPECT_LT(spec.max().item<double>(), 0.08);
  // A glossy dark sample photographs with a clipped highlight somewhere in the batch.
  EXPECT_GT((g.photo >= 0.999).sum().item<int64_t>(), 0);
  // Near-black finishes: a diffuse mean of 0.003-0.05 under a broad lobe, still dielectric.
  SynthConfig black = glossy;
  black.gloss_black_share = 1;
  at::Generator k = make_cpu_generator(4);
  SynthesisBatch n = Synthesizer(black).next(8, k);
  at::Tensor level = n.maps.diffuse.mean({1, 2, 3});
  EXPECT_GT(level.min().item<double>(), 0.003 - 1e-3);
  EXPECT_LT(level.max().item<double>(), 0.05 + 1e-3);
  EXPECT_GT(at::median(n.maps.roughness.mean({1, 2, 3})).item<double>(), 0.12);
  EXPECT_LT(n.maps.specular.mean({1, 2, 3}).max().item<double>(), 0.08);
  // Metals and fabrics never take a finish.
  for (const char* name : {"metal", "fabric", "ground"}) {
    SynthConfig c = small_config(), c0 = small_config();
    c.classes = c0.classes = {name};
    c.mix_probability = c0.mix_probability = 0;
    c.gloss_probability = 1;
    c0.gloss_probability = 0;
    at::Generator x = make_cpu_generator(6), y = make_cpu_generator(6);
    EXPECT_TRUE(at::equal(Synthesizer(c).next(4, x).maps.roughness,
                          Synthesizer(c0).next(4, y).maps.roughness))
        << name;
  }
}

// A batch of generator version `version`'s unmixed samples of `classes`, `gloss` of the
// finishable ones glossy.
SynthesisBatch draw_unmixed(int version, std::vector<std::string> classes, double gloss,
                            int64_t size, int64_t batch, uint64_t seed) {
  SynthConfig c = SynthConfig::for_version(version);
  c.size = size;
  c.classes = std::move(classes);
  c.mix_probability = 0;
  c.gloss_probability = gloss;
  at::Generator g = make_cpu_generator(seed);
  return Synthesizer(c).next(batch, g);
}

// Version `version` against version 6 on the same draws of `classes`: the matte samples are
// the same batch bit for bit (the version draws nothing more for them), and a glossy finish
// keeps version 6's diffuse and specular albedo (a varnish's colour and level do not follow
// the grain or the relief). Returns the all-glossy batches, version 6's first.
std::pair<SynthesisBatch, SynthesisBatch> glossy_against_version6(
    int version, const std::vector<std::string>& classes, int64_t size, int64_t batch,
    uint64_t seed) {
  EXPECT_TRUE(at::equal(draw_unmixed(6, classes, 0, size, batch, seed).photo,
                        draw_unmixed(version, classes, 0, size, batch, seed).photo));
  SynthesisBatch v6 = draw_unmixed(6, classes, 1, size, batch, seed);
  SynthesisBatch other = draw_unmixed(version, classes, 1, size, batch, seed);
  EXPECT_TRUE(at::equal(v6.maps.diffuse, other.maps.diffuse));
  EXPECT_TRUE(at::equal(v6.maps.specular, other.maps.specular));
  return {std::move(v6), std::move(other)};
}

TEST_F(SynthTest, Version8VariesTheClearFinishAndNothingElse) {
  // A glossy finish varies its roughness and relief within each sample, nothing else.
  const auto [v6, v8] = glossy_against_version6(8, {"wood", "leather", "paint"}, 64, 12, 21);
  auto spread = [](const at::Tensor& r) {
    at::Tensor l = r.log();
    return (l - l.mean({1, 2, 3}, true)).square().mean({1, 2, 3}).sqrt();
  };
  const at::Tensor s6 = spread(v6.maps.roughness), s8 = spread(v8.maps.roughness);
  EXPECT_GT(at::median(s8 - s6).item<double>(), 0.02) << s6 << s8;
  EXPECT_GE(v8.maps.roughness.min().item<double>(), 0.02 - 1e-6);
  EXPECT_LE(v8.maps.roughness.max().item<double>(), 1.0 + 1e-6);
  // The finish's pores add tilt, within a few degrees, and the normals stay unit vectors.
  const double t6 = tilt_degrees(v6.maps.normal).median().item<double>();
  const double t8 = tilt_degrees(v8.maps.normal).median().item<double>();
  EXPECT_GT(t8, t6);
  EXPECT_LT(t8, t6 + 6.0);
  EXPECT_LT((v8.maps.normal.norm(2, 1) - 1).abs().max().item<double>(), 1e-4);
  EXPECT_FALSE(at::equal(v6.photo, v8.photo));
  // Its settings: none before version 8, ranges checked.
  EXPECT_EQ(SynthConfig::for_version(7).finish_sheen_variation, 0.0);
  EXPECT_FALSE(SynthConfig::for_version(8).camera.meter_recorded);
  SynthConfig bad = small_config();
  bad.finish_sheen_variation = 2.5;
  EXPECT_EQ(code_of(bad), ErrorCode::kInvalidArgument);
  bad = small_config();
  bad.finish_pore_depth = -1e-4;
  EXPECT_EQ(code_of(bad), ErrorCode::kInvalidArgument);
}

TEST_F(SynthTest, Version9DrawsAchromaticLeatherPlasticPaintAndTiles) {
  auto draw = [](int version) {
    return draw_unmixed(version, {"leather", "plastic", "wood"}, 0, 32, 32, 23);
  };
  SynthesisBatch v6 = draw(6), v9 = draw(9);
  ASSERT_TRUE(at::equal(v6.class_ids, v9.class_ids));
  const at::Tensor lum6 = luminance(v6.maps.diffuse), lum9 = luminance(v9.maps.diffuse);
  auto chroma = [](const at::Tensor& d) { return (d - luminance(d)).abs().mean({1, 2, 3}); };
  const at::Tensor c6 = chroma(v6.maps.diffuse), c9 = chroma(v9.maps.diffuse);
  const int64_t wood = material_class_id("wood");
  int desaturated = 0, eligible = 0;
  for (int64_t b = 0; b < 32; ++b) {
    const bool same = at::equal(v6.maps.diffuse[b], v9.maps.diffuse[b]);
    if (v9.class_ids[b].item<int64_t>() == wood) {
      EXPECT_TRUE(same) << b;  // not a class people own in black and white
      continue;
    }
    ++eligible;
    if (same) continue;
    ++desaturated;
    // The same luminance, at most a fifth of the chroma.
    EXPECT_LT((lum9[b] - lum6[b]).abs().max().item<double>(), 1e-4) << b;
    EXPECT_LE(c9[b].item<double>(), 0.2 * c6[b].item<double>() + 1e-6) << b;
  }
  EXPECT_GT(desaturated, eligible / 6) << desaturated << " of " << eligible;
  EXPECT_LT(desaturated, eligible * 2 / 3) << desaturated << " of " << eligible;
  EXPECT_TRUE(at::equal(v6.maps.roughness, v9.maps.roughness));
  EXPECT_EQ(SynthConfig::for_version(8).achromatic_share, 0.0);
  EXPECT_EQ(SynthConfig::for_version(9).finish_sheen_variation, 0.0);
  SynthConfig bad = small_config();
  bad.achromatic_share = 1.5;
  EXPECT_EQ(code_of(bad), ErrorCode::kInvalidArgument);
}

TEST_F(SynthTest, Version10LevelsTheReliefUnderSomeClearFinishes) {
  const auto [v6, v10] = glossy_against_version6(10, {"leather", "plastic", "wood"}, 32, 24, 29);
  EXPECT_TRUE(at::equal(v6.maps.roughness, v10.maps.roughness));
  const at::Tensor t6 = tilt_degrees(v6.maps.normal).mean({1, 2, 3});
  const at::Tensor t10 = tilt_degrees(v10.maps.normal).mean({1, 2, 3});
  int levelled = 0;
  for (int64_t b = 0; b < 24; ++b) {
    const double a = t6[b].item<double>(), c = t10[b].item<double>();
    if (at::equal(v6.maps.normal[b], v10.maps.normal[b])) continue;
    ++levelled;
    EXPECT_LT(c, 0.8 * a + 1e-3) << b;  // slopes scaled by at most a half
  }
  EXPECT_GT(levelled, 4);
  EXPECT_LT(levelled, 20);
  EXPECT_LT((v10.maps.normal.norm(2, 1) - 1).abs().max().item<double>(), 1e-4);
  EXPECT_EQ(SynthConfig::for_version(9).finish_levelling_share, 0.0);
  EXPECT_EQ(SynthConfig::for_version(10).achromatic_share, 0.0);
  SynthConfig bad = small_config();
  bad.finish_levelling_share = -0.1;
  EXPECT_EQ(code_of(bad), ErrorCode::kInvalidArgument);
}

TEST_F(SynthTest, OlderGeneratorVersionsDrawTheirOwnSettings) {
  // Versions 10-12's additions: each from its version on, none in versions 7-9 (which branch
  // from version 6); version 13's in version 13 alone.
  for (int v = kOldestGeneratorVersion; v <= kNewestGeneratorVersion; ++v) {
    SCOPED_TRACE(v);
    const SynthConfig c = SynthConfig::for_version(v);
    EXPECT_EQ(c.camera.scene_white_balance_max, v == 13 ? 0.4 : 0.0);
    EXPECT_EQ(c.camera.flash_falloff_max, v >= 12 ? 4.0 : 0.0);
    EXPECT_EQ(c.overrides_for("wood").count("rift_chance"), v >= 11 ? 1u : 0u);
    EXPECT_EQ(c.finish_levelling_share, v >= 10 ? 0.5 : 0.0);
  }
  // The current version is the default settings, batch for batch.
  SynthConfig now = SynthConfig::for_version(kGeneratorVersion), plain = small_config();
  now.size = plain.size;
  at::Generator a = make_cpu_generator(5), b = make_cpu_generator(5);
  SynthesisBatch x = Synthesizer(now).next(4, a), y = Synthesizer(plain).next(4, b);
  EXPECT_TRUE(at::equal(x.photo, y.photo));
  EXPECT_TRUE(at::equal(x.maps.diffuse, y.maps.diffuse));
  // Version 4's near-black finishes start at 0.01, version 5's at 0.003 (the same draws).
  at::Tensor levels[2];
  for (int v : {4, 5}) {
    SynthConfig c = SynthConfig::for_version(v);
    c.size = 32;
    c.classes = {"paint"};
    c.mix_probability = 0;
    c.gloss_probability = c.gloss_dark_share = c.gloss_black_share = 1;
    at::Generator g = make_cpu_generator(8);
    levels[v - 4] = Synthesizer(c).next(16, g).maps.diffuse.mean({1, 2, 3});
  }
  EXPECT_GT(levels[0].min().item<double>(), 0.01 - 1e-3);
  EXPECT_LT(levels[1].min().item<double>(), 0.008);
  EXPECT_TRUE((levels[1] <= levels[0] + 1e-6).all().item<bool>());
  // Version 6 meters dark glossy finishes harder than version 5, and nothing else: the same
  // draws, the same maps, brighter near-black photos; matte photos unchanged bit for bit.
  // Version 7 draws the same maps too and never records a photo darker than version 6 does.
  at::Tensor photos[3][2];  // [version - 5][glossy]
  Svbrdf drawn[3];
  for (int v : {5, 6, 7}) {
    for (int glossy : {0, 1}) {
      SynthConfig c = SynthConfig::for_version(v);
      c.size = 32;
      c.classes = {"paint", "leather"};
      c.mix_probability = 0;
      c.gloss_probability = glossy;
      c.gloss_dark_share = c.gloss_black_share = 1;
      at::Generator g = make_cpu_generator(11);
      SynthesisBatch batch = Synthesizer(c).next(16, g);
      photos[v - 5][glossy] = batch.photo.mean({1, 2, 3});
      if (glossy) drawn[v - 5] = batch.maps;
    }
  }
  EXPECT_TRUE(at::equal(photos[0][0], photos[1][0]));
  for (int v : {1, 2}) {
    EXPECT_TRUE(at::equal(drawn[0].diffuse, drawn[v].diffuse)) << v + 5;
    EXPECT_TRUE(at::equal(drawn[0].roughness, drawn[v].roughness)) << v + 5;
  }
  const at::Tensor brighter = photos[1][1] / photos[0][1];
  EXPECT_TRUE((brighter >= 1 - 1e-6).all().item<bool>()) << brighter;
  EXPECT_GT(at::median(brighter).item<double>(), 1.2) << brighter;
  EXPECT_LE(brighter.max().item<double>(), 8.0 + 1e-3);  // still within the metering bound
  for (int glossy : {0, 1}) {
    EXPECT_TRUE((photos[2][glossy] >= photos[1][glossy] * (1 - 2e-3)).all().item<bool>())
        << glossy;
  }
  EXPECT_GT(at::median(photos[2][1] / photos[1][1]).item<double>(), 1.05);
  EXPECT_FALSE(SynthConfig::for_version(6).camera.meter_recorded);
  EXPECT_TRUE(SynthConfig::for_version(7).camera.meter_recorded);
  SynthConfig boost = small_config();
  for (double bad : {0.5, 3.5}) {
    boost.dark_gloss_metering_boost = bad;
    EXPECT_EQ(code_of(boost), ErrorCode::kInvalidArgument) << bad;
  }
  at::Generator w = make_cpu_generator(1);
  EXPECT_THROW(simulate_flash_photo(constant_svbrdf(2, 8, 8, 0.1, 0.5, 0.04), ideal_camera(), w,
                                    at::ones({3})),
               Error);
  // The metering bound is the photo's: a bound of 1 is no metering at all, whatever its
  // strength (the same draws either way).
  SynthConfig bounded = small_config(), unmetered = small_config();
  bounded.camera.max_metering_gain = 1.0;
  unmetered.camera.auto_exposure = 0.0;
  at::Generator c = make_cpu_generator(6), d = make_cpu_generator(6), e = make_cpu_generator(6);
  const at::Tensor metered = Synthesizer(small_config()).next(4, e).photo;
  const at::Tensor flat = Synthesizer(bounded).next(4, c).photo;
  EXPECT_TRUE(at::equal(flat, Synthesizer(unmetered).next(4, d).photo));
  EXPECT_FALSE(at::equal(flat, metered));
  // Class overrides reach the generators: version 2's wood streaks less than version 6's
  // (whose woods, unlike version 12's, are never rift-sawn).
  SynthConfig wood2 = SynthConfig::for_version(2), wood5 = SynthConfig::for_version(6);
  wood2.size = wood5.size = 64;
  for (SynthConfig* w : {&wood2, &wood5}) {
    w->classes = {"wood"};
    w->mix_probability = w->gloss_probability = 0;
  }
  wood2.camera = wood5.camera;  // only the generator's ranges differ
  at::Generator f = make_cpu_generator(9), g = make_cpu_generator(9);
  EXPECT_FALSE(at::equal(Synthesizer(wood2).next(4, f).maps.diffuse,
                         Synthesizer(wood5).next(4, g).maps.diffuse));
  EXPECT_EQ(SynthConfig::for_version(2).overrides_for("wood").at("grain").hi, 1.0);
  EXPECT_TRUE(SynthConfig::for_version(2).overrides_for("stone").empty());
  // Versions this code cannot draw, and overrides its generators refuse.
  EXPECT_THROW(SynthConfig::for_version(1), Error);
  EXPECT_THROW(SynthConfig::for_version(kNewestGeneratorVersion + 1), Error);
  SynthConfig bad = small_config();
  bad.class_overrides["wood"]["sheen"] = {0, 1};
  EXPECT_EQ(code_of(bad), ErrorCode::kInvalidArgument);
  bad = small_config();
  bad.version = 1;
  EXPECT_EQ(code_of(bad), ErrorCode::kInvalidArgument);
}

TEST_F(SynthTest, DihedralTransformsCommuteWithFlashRendering) {
  at::Generator gen = make_cpu_generator(4);
  Svbrdf maps = make_material_generator("tiles")->generate(1, 32, 32, gen);
  at::Tensor rendered = render_flash(maps);
  for (int code = 0; code < 8; ++code) {
    SCOPED_TRACE(code);
    Svbrdf turned = apply_dihedral(maps, {code});
    // Transform the rendering the same way by carrying it in a map slot.
    Svbrdf carrier = maps;
    carrier.diffuse = rendered;
    at::Tensor expected = apply_dihedral(carrier, {code}).diffuse;
    EXPECT_TRUE(at::allclose(render_flash(turned), expected, 1e-4, 1e-5));
  }
  EXPECT_THROW(apply_dihedral(maps, {9}), Error);
  EXPECT_THROW(apply_dihedral(maps, {0, 1}), Error);
}

TEST_F(SynthTest, InverseDihedralUndoesEveryTransform) {
  at::Generator gen = make_cpu_generator(5);
  Svbrdf maps = make_material_generator("wood")->generate(1, 16, 16, gen);
  for (int code = 0; code < 8; ++code) {
    SCOPED_TRACE(code);
    Svbrdf back = apply_dihedral(apply_dihedral(maps, {code}), {inverse_dihedral(code)});
    EXPECT_TRUE(back.normal.equal(maps.normal));
    EXPECT_TRUE(back.diffuse.equal(maps.diffuse));
    const at::Tensor photo = at::rand({2, 3, 16, 16}, gen);
    EXPECT_TRUE(apply_dihedral_image(apply_dihedral_image(photo, code), inverse_dihedral(code))
                    .equal(photo));
    // The image transform is the one apply_dihedral gives the maps' pixels.
    EXPECT_TRUE(
        apply_dihedral_image(maps.roughness, code).equal(apply_dihedral(maps, {code}).roughness));
  }
  EXPECT_NE(inverse_dihedral(5), 5);  // quarter turns are not their own inverse
  EXPECT_THROW(inverse_dihedral(8), Error);
  EXPECT_THROW(apply_dihedral_image(at::zeros({1, 3, 8, 16}), 4), Error);
}

}  // namespace
}  // namespace flashmat
