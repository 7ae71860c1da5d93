// Synthetic batches: class draws, generation grouped by class, mixing, orientation, photos.
#include "flashmat/synth/synth.h"

#include <ATen/CPUGeneratorImpl.h>

#if defined(__GLIBC__)
#endif

#include <algorithm>
#include <cmath>

#include "flashmat/base/error.h"
#include "flashmat/maps/map_io.h"  // luminance
#include "flashmat/synth/noise.h"

namespace flashmat {
namespace {

void require(bool ok, const std::string& what) {
  if (!ok) throw Error(ErrorCode::kInvalidArgument, "SynthConfig: " + what);
}

at::Device parse_device(const std::string& name) {
  try {
    at::Device device(name);
    if (device.is_cuda() && !at::hasCUDA()) {
      throw Error(ErrorCode::kUnsupported,
                  "SynthConfig: device '" + name + "' requested but this build has no CUDA");
    }
    return device;
  } catch (const c10::Error&) {
    throw Error(ErrorCode::kInvalidArgument, "SynthConfig: unknown device '" + name + "'");
  }
}

Svbrdf index_select(const Svbrdf& m, const at::Tensor& index) {
  return {m.normal.index_select(0, index), m.diffuse.index_select(0, index),
          m.roughness.index_select(0, index), m.specular.index_select(0, index)};
}

at::Tensor long_index(const std::vector<int64_t>& v, const at::Device& device) {
  return at::tensor(v, at::kLong).to(device);
}

// Generates one material per entry of `classes`, grouping equal classes into one call, and
// returns them in entry order.
Svbrdf generate_grouped(const std::vector<int>& classes,
                        const std::vector<std::unique_ptr<MaterialGenerator>>& generators,
                        int64_t size, at::Generator& gen, const at::TensorOptions& options) {
  std::vector<Svbrdf> parts;
  std::vector<int64_t> position(classes.size());
  int64_t next = 0;
  for (size_t c = 0; c < generators.size(); ++c) {
    std::vector<int64_t> members;
    for (size_t i = 0; i < classes.size(); ++i) {
      if (classes[i] == int(c)) members.push_back(int64_t(i));
    }
    if (members.empty()) continue;
    parts.push_back(generators[c]->generate(int64_t(members.size()), size, size, gen, options));
    for (int64_t i : members) position[i] = next++;
  }
  if (parts.size() == 1) return parts[0];
  return index_select(cat(parts), long_index(position, options.device()));
}

// A separable box blur of radius r (reflected borders), twice: close to a Gaussian.
at::Tensor smooth(const at::Tensor& x, int64_t r) {
  at::Tensor y = x;
  for (int i = 0; i < 2; ++i)
    y = at::avg_pool2d(at::reflection_pad2d(y, {r, r, r, r}), {2 * r + 1, 2 * r + 1}, {1, 1});
  return y;
}

// Per-sample standardisation of [B,1,H,W] (zero mean, unit standard deviation).
at::Tensor standardise(const at::Tensor& x) {
  at::Tensor c = x - x.mean({1, 2, 3}, true);
  return c / c.square().mean({1, 2, 3}, true).sqrt().clamp_min(1e-6);
}

// Version 8's non-uniform clear finish on the glossy samples `m` (normals, diffuse and
// roughness already those of the finish): the grain field is the diffuse's fine structure
// (log luminance minus its blur), which is where the finish sinks into pores and open grain.
// `sheen` [n] scales the log-roughness field, `grain_weight` [n] in [-1, 1] is its share (and
// sign) of the grain field against low-frequency `patches` [n,1,H,W] (wear, brush marks,
// orange peel), `depth` [n] is the finish's own pore depth in plane units.
Svbrdf vary_finish(const Svbrdf& m, const at::Tensor& sheen, const at::Tensor& grain_weight,
                   const at::Tensor& depth, const at::Tensor& patches) {
  auto column = [](const at::Tensor& v) { return v.view({-1, 1, 1, 1}); };
  at::Tensor log_lum = (luminance(m.diffuse) + 1e-3).log();
  at::Tensor grain = standardise(log_lum - smooth(log_lum, 4));
  at::Tensor w = column(grain_weight);
  at::Tensor field = w * standardise(smooth(grain, 1)) + (1.0 - w.square()).sqrt() * patches;
  at::Tensor roughness = (m.roughness * (column(sheen) * field).exp()).clamp(0.02, 1.0);
  // The finish sinks where the grain is dark (pores, open grain): its slopes add to the
  // material's (-dh/dx is n_x / n_z).
  at::Tensor pore = noise::height_to_normal(column(depth) * grain);
  at::Tensor sx = m.normal.narrow(1, 0, 1) / m.normal.narrow(1, 2, 1).clamp_min(1e-3) +
                  pore.narrow(1, 0, 1) / pore.narrow(1, 2, 1);
  at::Tensor sy = m.normal.narrow(1, 1, 1) / m.normal.narrow(1, 2, 1).clamp_min(1e-3) +
                  pore.narrow(1, 1, 1) / pore.narrow(1, 2, 1);
  return {unit_length(at::cat({sx, sy, at::ones_like(sx)}, 1)), m.diffuse, roughness, m.specular};
}

}  // namespace

void check_generator_version(int version) {
  require(version >= kOldestGeneratorVersion && version <= kNewestGeneratorVersion,
          "generator version must be in [" + std::to_string(kOldestGeneratorVersion) + ", " +
              std::to_string(kNewestGeneratorVersion) + "], got " + std::to_string(version));
}

void SynthConfig::validate() const {
  require(size >= 16 && size <= 4096, "size must be in [16, 4096]");
  for (const auto& name : classes) {
    try {
      material_class_id(name);
    } catch (const Error& e) {
      require(false, std::string("classes: ") + e.what());
    }
  }
  for (const auto& [name, weight] : class_weights) {
    try {
      material_class_id(name);
    } catch (const Error& e) {
      require(false, std::string("class_weights: ") + e.what());
    }
    require(weight >= 0 && weight <= 100, "class_weights must be in [0, 100]");
  }
  require(mix_probability >= 0 && mix_probability <= 1, "mix_probability must be in [0, 1]");
  require(gloss_probability >= 0 && gloss_probability <= 1, "gloss_probability not in [0, 1]");
  require(gloss_dark_share >= 0 && gloss_dark_share <= 1, "gloss_dark_share not in [0, 1]");
  require(gloss_black_share >= 0 && gloss_black_share <= 1, "gloss_black_share not in [0, 1]");
  require(gloss_black_mean_min > 0 && gloss_black_mean_min <= kGlossBlackMeanMax,
          "gloss_black_mean_min not in (0, kGlossBlackMeanMax]");
  require(finish_sheen_variation >= 0 && finish_sheen_variation <= 2,
          "finish_sheen_variation not in [0, 2]");
  require(finish_pore_depth >= 0 && finish_pore_depth <= 0.005,
          "finish_pore_depth not in [0, 0.005]");
  require(achromatic_share >= 0 && achromatic_share <= 1, "achromatic_share not in [0, 1]");
  require(finish_levelling_share >= 0 && finish_levelling_share <= 1,
          "finish_levelling_share not in [0, 1]");
  require(dark_gloss_metering_boost >= 1 && dark_gloss_metering_boost <= 3,
          "dark_gloss_metering_boost not in [1, 3]");
  for (const auto& [name, overrides] : class_overrides) {
    try {
      make_material_generator(name, overrides);
    } catch (const Error& e) {
      require(false, std::string("class_overrides: ") + e.what());
    }
  }
  check_generator_version(version);
  const CameraEffects& c = camera;
  require(c.max_flash_offset >= 0 && c.max_flash_offset <= 2, "max_flash_offset not in [0, 2]");
  require(c.exposure_stops >= 0 && c.exposure_stops <= 4, "exposure_stops not in [0, 4]");
  require(c.white_balance >= 0 && c.white_balance <= 1, "white_balance not in [0, 1]");
  require(c.shot_noise_max >= 0 && c.shot_noise_max <= 0.1, "shot_noise_max not in [0, 0.1]");
  require(c.read_noise_max >= 0 && c.read_noise_max <= 0.2, "read_noise_max not in [0, 0.2]");
  require(c.auto_exposure >= 0 && c.auto_exposure <= 1, "auto_exposure not in [0, 1]");
  require(c.max_metering_gain >= 1 && c.max_metering_gain <= 64,
          "max_metering_gain not in [1, 64]");
  require(c.highlight_rolloff_probability >= 0 && c.highlight_rolloff_probability <= 1,
          "highlight_rolloff_probability not in [0, 1]");
  require(c.flash_falloff_max >= 0 && c.flash_falloff_max <= 8, "flash_falloff_max not in [0, 8]");
  require(c.scene_white_balance_max >= 0 && c.scene_white_balance_max <= 1,
          "scene_white_balance_max not in [0, 1]");
  require(c.sharpen_probability >= 0 && c.sharpen_probability <= 1,
          "sharpen_probability not in [0, 1]");
  require(c.jpeg_probability >= 0 && c.jpeg_probability <= 1, "jpeg_probability not in [0, 1]");
  require(c.jpeg_quality_min >= 1 && c.jpeg_quality_min <= c.jpeg_quality_max &&
              c.jpeg_quality_max <= 100,
          "JPEG qualities must satisfy 1 <= min <= max <= 100");
  require(c.quantize || c.jpeg_probability == 0, "JPEG compression needs quantize");
  parse_device(device);
}

SynthConfig SynthConfig::for_version(int version) {
  check_generator_version(version);
  SynthConfig c;
  c.version = version;
  if (version == 7) c.camera.meter_recorded = true;
  if (version == 8) {
    c.finish_sheen_variation = 0.6;
    c.finish_pore_depth = 0.0008;
  }
  if (version == 9) c.achromatic_share = 0.4;
  if (version == 13) c.camera.scene_white_balance_max = 0.4;
  // The defaults are version 12's; versions 7-9 branch from version 6, not from 10.
  if (version <= 11) c.camera.flash_falloff_max = 0.0;
  if (version <= 10) c.class_overrides.erase("wood");
  if (version <= 9) c.finish_levelling_share = 0.0;
  if (version <= 5) c.dark_gloss_metering_boost = 1.0;
  if (version <= 4) {
    c.camera.auto_exposure = 0.5;
    c.camera.max_metering_gain = 4.0;
    c.gloss_black_mean_min = 0.01;
  }
  if (version <= 3) c.gloss_black_share = 0.0;
  if (version <= 2) {
    c.camera.white_balance = 0.05;
    c.camera.sharpen_probability = 0.0;
    c.camera.jpeg_probability = 0.0;
    c.class_overrides["wood"]["grain"] = {0.3, 1.0};
  }
  return c;
}

ParameterOverrides SynthConfig::overrides_for(const std::string& class_name) const {
  const auto it = class_overrides.find(class_name);
  return it == class_overrides.end() ? ParameterOverrides{} : it->second;
}

Synthesizer::Synthesizer(SynthConfig config) : config_(std::move(config)) {
  config_.validate();
  for (const auto& name : material_class_names()) {
    generators_.push_back(make_material_generator(name, config_.overrides_for(name)));
  }
  if (config_.classes.empty()) config_.classes = material_class_names();
  double total = 0;
  for (const auto& name : config_.classes) {
    class_ids_.push_back(material_class_id(name));
    auto w = config_.class_weights.find(name);
    total += w == config_.class_weights.end() ? 1.0 : w->second;
    class_cdf_.push_back(total);
  }
  require(total > 0, "class_weights leave no class to draw");
  for (double& c : class_cdf_) c /= total;
  static const std::vector<std::string> kGlossy = {"paint", "plastic", "leather",
                                                   "wood",  "stone",   "tiles"};
  static const std::vector<std::string> kAchromatic = {"leather", "plastic", "paint", "tiles"};
  for (const auto& name : material_class_names()) {
    takes_gloss_.push_back(std::find(kGlossy.begin(), kGlossy.end(), name) != kGlossy.end());
    takes_achromatic_.push_back(std::find(kAchromatic.begin(), kAchromatic.end(), name) !=
                                kAchromatic.end());
  }
}

SynthesisBatch Synthesizer::next(int64_t batch, at::Generator& gen) const {
  if (batch < 1) throw Error(ErrorCode::kInvalidArgument, "Synthesizer: batch must be >= 1");
  at::NoGradGuard no_grad;
  const at::TensorOptions options =
      at::TensorOptions().dtype(at::kFloat).device(parse_device(config_.device));
  auto draw_class = [&](double u) {
    size_t i =
        size_t(std::upper_bound(class_cdf_.begin(), class_cdf_.end(), u) - class_cdf_.begin());
    return class_ids_[std::min(i, class_ids_.size() - 1)];
  };

  // Every per-sample choice is drawn up front, so the random stream is fixed by the batch size.
  at::Tensor u = at::rand({batch, 9}, gen, at::kDouble);
  auto acc = u.accessor<double, 2>();
  auto log_uniform = [](double t, double lo, double hi) {
    return float(std::exp(std::log(lo) + t * (std::log(hi) - std::log(lo))));
  };
  std::vector<int> primary(batch), secondary, codes(batch);
  std::vector<int64_t> mixed, glossy;
  std::vector<float> gloss_roughness, dark_gain, black_mean;  // per glossy sample
  std::vector<float> metering_boost(batch, 1.f);
  for (int64_t b = 0; b < batch; ++b) {
    primary[b] = draw_class(acc[b][0]);
    if (acc[b][1] < config_.mix_probability) {
      mixed.push_back(b);
      secondary.push_back(draw_class(acc[b][2]));
    }
    codes[b] = config_.dihedral ? std::min(7, int(acc[b][3] * 8)) : 0;
    if (takes_gloss_[primary[b]] && acc[b][4] < config_.gloss_probability) {
      const bool dark = acc[b][5] < config_.gloss_dark_share;
      const bool black = dark && acc[b][6] < config_.gloss_black_share;
      glossy.push_back(b);
      gloss_roughness.push_back(black ? log_uniform(acc[b][7], 0.15, 0.5)
                                      : log_uniform(acc[b][7], 0.05, 0.45));
      dark_gain.push_back(dark && !black ? float(0.1 + 0.4 * acc[b][8]) : 1.f);
      black_mean.push_back(
          black ? log_uniform(acc[b][8], config_.gloss_black_mean_min, kGlossBlackMeanMax) : 0.f);
      if (dark) metering_boost[b] = float(config_.dark_gloss_metering_boost);
    }
  }

  Svbrdf maps = generate_grouped(primary, generators_, config_.size, gen, options);
  if (config_.achromatic_share > 0) {
    // Desaturated before any finish darkens it, so a near-black one is black, not dark brown.
    at::Tensor a = at::rand({batch, 2}, gen, at::kDouble);
    auto aa = a.accessor<double, 2>();
    std::vector<float> tint(batch, 1.f);
    for (int64_t b = 0; b < batch; ++b)
      if (takes_achromatic_[primary[b]] && aa[b][0] < config_.achromatic_share)
        tint[b] = float(0.2 * aa[b][1]);
    at::Tensor k = at::tensor(tint, at::kFloat).to(options.device()).view({-1, 1, 1, 1});
    at::Tensor lum = luminance(maps.diffuse);
    maps.diffuse = at::where(k < 1, (lum + (maps.diffuse - lum) * k).clamp(0.0, 1.0), maps.diffuse);
  }
  if (!glossy.empty()) {
    // A clear finish: low roughness that keeps the square root of the material's own pattern
    // (grooves and grout stay rougher than the faces), the diffuse optionally darkened, or
    // rescaled to a near-black mean (black_mean > 0) keeping its pattern and hue.
    auto column = [&](const std::vector<float>& v) {
      return at::tensor(v, at::kFloat).to(options.device()).view({-1, 1, 1, 1});
    };
    at::Tensor index = long_index(glossy, options.device());
    at::Tensor r = maps.roughness.index_select(0, index);
    at::Tensor pattern = (r / r.mean({1, 2, 3}, true).clamp_min(1e-3)).sqrt();
    maps.roughness =
        maps.roughness.index_copy(0, index, (column(gloss_roughness) * pattern).clamp(0.02, 1.0));
    at::Tensor d = maps.diffuse.index_select(0, index);
    at::Tensor target = column(black_mean);
    at::Tensor to_black = target / d.mean({1, 2, 3}, true).clamp_min(1e-4);
    at::Tensor gain = at::where(target > 0, to_black, column(dark_gain));
    maps.diffuse = maps.diffuse.index_copy(0, index, (d * gain).clamp(0.0, 1.0));
    if (config_.finish_sheen_variation > 0 || config_.finish_pore_depth > 0) {
      const int64_t n = int64_t(glossy.size());
      at::Tensor v = at::rand({n, 3}, gen, at::kFloat).to(options.device());
      at::Tensor scales = at::rand({2}, gen, at::kDouble);
      noise::FbmOptions o;
      o.cells = 2 + 4 * scales[0].item<double>();
      o.octaves = 4;
      o.stretch = 1 + 3 * scales[1].item<double>();  // brush marks; orientation comes later
      at::Tensor patches = noise::fbm({n, 1, config_.size, config_.size, options}, o, gen);
      Svbrdf finish =
          vary_finish(index_select(maps, index), v.select(1, 0) * config_.finish_sheen_variation,
                      v.select(1, 1) * 2 - 1, v.select(1, 2) * config_.finish_pore_depth, patches);
      maps.normal = maps.normal.index_copy(0, index, finish.normal);
      maps.roughness = maps.roughness.index_copy(0, index, finish.roughness);
    }
    if (config_.finish_levelling_share > 0) {
      // Slopes scaled by k, as slope_gain_method (eval.h) scales a prediction's: 1 for a
      // finish that keeps the relief.
      const int64_t n = int64_t(glossy.size());
      at::Tensor l = at::rand({n, 2}, gen, at::kFloat);
      at::Tensor k = at::where(l.select(1, 0) < config_.finish_levelling_share,
                               0.5 * l.select(1, 1), at::ones({n}))
                         .to(options.device())
                         .view({-1, 1, 1, 1});
      at::Tensor nm = maps.normal.index_select(0, index);
      at::Tensor levelled = at::where(k < 1, scale_slopes(nm, k), nm);
      maps.normal = maps.normal.index_copy(0, index, levelled);
    }
  }
  if (!mixed.empty()) {
    const int64_t m = int64_t(mixed.size());
    Svbrdf other = generate_grouped(secondary, generators_, config_.size, gen, options);
    at::Tensor mask = random_mix_mask(m, config_.size, config_.size, gen, options);
    at::Tensor index = long_index(mixed, options.device());
    Svbrdf blend = mix_materials(index_select(maps, index), other, mask);
    maps.normal = maps.normal.index_copy(0, index, blend.normal);
    maps.diffuse = maps.diffuse.index_copy(0, index, blend.diffuse);
    maps.roughness = maps.roughness.index_copy(0, index, blend.roughness);
    maps.specular = maps.specular.index_copy(0, index, blend.specular);
  }
  maps = apply_dihedral(maps, codes);

  SynthesisBatch out;
  out.photo = simulate_flash_photo(maps, config_.camera, gen, at::tensor(metering_boost));
  out.maps = std::move(maps);
  out.class_ids = at::tensor(std::vector<int64_t>(primary.begin(), primary.end()), at::kLong)
                      .to(options.device());
  return out;
}

SynthesisBatch synthesize(int64_t batch, const SynthConfig& config, at::Generator& gen) {
  return Synthesizer(config).next(batch, gen);
}

at::Generator make_cpu_generator(uint64_t seed) {
  return at::make_generator<at::CPUGeneratorImpl>(seed);
}

}  // namespace flashmat
