// Material generators: registry, parameters, determinism, and physically plausible values.
#include "flashmat/synth/materials.h"

#include <gtest/gtest.h>

#include "flashmat/base/error.h"
#include "flashmat/synth/synth.h"

namespace flashmat {
namespace {

class MaterialsTest : public ::testing::Test {
 protected:
  void SetUp() override { at::set_num_threads(2); }
};

void expect_valid_maps(const Svbrdf& m, const std::string& what) {
  SCOPED_TRACE(what);
  EXPECT_NO_THROW(m.check());
  at::Tensor len = m.normal.square().sum(1).sqrt();
  EXPECT_LT((len - 1).abs().max().item<double>(), 1e-4);
  EXPECT_GT(m.normal.narrow(1, 2, 1).min().item<double>(), 0.0);
  EXPECT_GE(m.diffuse.min().item<double>(), 0.0);
  EXPECT_LE(m.diffuse.max().item<double>(), 1.0);
  EXPECT_GE(m.roughness.min().item<double>(), 0.02 - 1e-6);
  EXPECT_LE(m.roughness.max().item<double>(), 1.0);
  EXPECT_GE(m.specular.min().item<double>(), 0.0);
  EXPECT_LE(m.specular.max().item<double>(), 1.0);
  EXPECT_FALSE(at::isnan(m.normal).any().item<bool>());
}

TEST_F(MaterialsTest, EveryClassNameResolves) {
  const auto& names = material_class_names();
  ASSERT_EQ(names.size(), 9u);
  for (size_t i = 0; i < names.size(); ++i) {
    auto g = make_material_generator(names[i]);
    EXPECT_EQ(g->name(), names[i]);
    EXPECT_EQ(g->class_id(), int(i));
    EXPECT_EQ(material_class_id(names[i]), int(i));
    EXPECT_FALSE(g->parameters().empty());
  }
}

TEST_F(MaterialsTest, UnknownNamesAndBadParametersThrow) {
  try {
    make_material_generator("velvet");
    FAIL() << "no throw";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kInvalidArgument);
    EXPECT_NE(std::string(e.what()).find("wood"), std::string::npos);  // lists the valid names
  }
  auto code_of = [](auto&& f) {
    try {
      f();
    } catch (const Error& e) {
      return e.code();
    }
    return ErrorCode::kUnsupported;
  };
  EXPECT_EQ(code_of([] {
              make_material_generator("wood", {{"no_such", {0, 1}}});
            }),
            ErrorCode::kInvalidArgument);
  EXPECT_EQ(code_of([] {
              make_material_generator("wood", {{"roughness", {0.5, 2.0}}});
            }),
            ErrorCode::kInvalidArgument);
  EXPECT_EQ(code_of([] {
              make_material_generator("wood", {{"roughness", {0.6, 0.4}}});
            }),
            ErrorCode::kInvalidArgument);
  auto g = make_material_generator("wood", {{"roughness", {0.5, 0.5}}});
  EXPECT_EQ(g->parameter("roughness").range.lo, 0.5);
  EXPECT_THROW(g->parameter("nope"), Error);
  at::Generator gen = make_cpu_generator(0);
  EXPECT_THROW(g->generate(0, 64, 64, gen), Error);
}

TEST_F(MaterialsTest, SameSeedSameMaterialsDifferentSeedDifferent) {
  for (const auto& name : material_class_names()) {
    SCOPED_TRACE(name);
    auto g = make_material_generator(name);
    at::Generator a = make_cpu_generator(11), b = make_cpu_generator(11),
                  c = make_cpu_generator(12);
    Svbrdf ma = g->generate(3, 64, 64, a), mb = g->generate(3, 64, 64, b);
    Svbrdf mc = g->generate(3, 64, 64, c);
    EXPECT_TRUE(at::equal(ma.normal, mb.normal));
    EXPECT_TRUE(at::equal(ma.diffuse, mb.diffuse));
    EXPECT_TRUE(at::equal(ma.roughness, mb.roughness));
    EXPECT_TRUE(at::equal(ma.specular, mb.specular));
    EXPECT_FALSE(at::equal(ma.diffuse, mc.diffuse));
  }
}

TEST_F(MaterialsTest, AllClassesGiveValidMapsWithPlausibleStatistics) {
  at::Generator gen = make_cpu_generator(21);
  for (const auto& name : material_class_names()) {
    auto g = make_material_generator(name);
    Svbrdf m = g->generate(12, 96, 96, gen);
    expect_valid_maps(m, name);
    SCOPED_TRACE(name);
    // Structure: gentle relief almost everywhere (tilt > 0.25 degrees) and varying albedo.
    EXPECT_GT((m.normal.narrow(1, 2, 1) < 0.99999).to(at::kFloat).mean().item<double>(), 0.5);
    EXPECT_GT(m.diffuse.std({2, 3}).mean().item<double>(), 1e-3);
    const double median_rough = m.roughness.median().item<double>();
    EXPECT_GT(median_rough, 0.05);
    EXPECT_LT(median_rough, 1.0);
    if (name == "metal") continue;
    // Dielectrics: grey specular 0.02-0.08, diffuse mostly 0.01-0.9.
    EXPECT_GE(m.specular.min().item<double>(), 0.02);
    EXPECT_LE(m.specular.max().item<double>(), 0.08);
    at::Tensor spread = m.specular.amax(1) - m.specular.amin(1);
    EXPECT_LT(spread.max().item<double>(), 1e-6);
    const double median_diffuse = m.diffuse.median().item<double>();
    EXPECT_GT(median_diffuse, 0.01);
    EXPECT_LT(median_diffuse, 0.7);
  }
}

TEST_F(MaterialsTest, CleanMetalHasBrightSpecularAndDarkDiffuse) {
  auto g = make_material_generator("metal", {{"rust_chance", {0, 0}}});
  at::Generator gen = make_cpu_generator(5);
  Svbrdf m = g->generate(16, 64, 64, gen);
  expect_valid_maps(m, "metal");
  EXPECT_GE(m.specular.mean(1).min().item<double>(), 0.5);
  EXPECT_LE(m.diffuse.max().item<double>(), 0.05);
}

TEST_F(MaterialsTest, RiftSawnWoodHasStraightHighContrastGrain) {
  // Rift-sawn boards (generator version 11): rings crossing the board as straight parallel
  // lines along the grain (x), with stained latewood. Against the default flat-sawn boards of
  // the same seed: more contrast at fine scale, and grain that stays straighter along x.
  auto draw = [](const ParameterOverrides& overrides) {
    at::Generator gen = make_cpu_generator(31);
    return make_material_generator("wood", overrides)->generate(16, 128, 128, gen);
  };
  const Svbrdf flat = draw({}), rift = draw({{"rift_chance", {1, 1}}});
  expect_valid_maps(rift, "rift-sawn wood");
  // Fine-scale log-luminance contrast (9-pixel high-pass), and how alike it stays 32 pixels
  // along the grain: straight (if wavy) rings keep more of it than the arches of flat-sawn
  // boards.
  struct Grain {
    double contrast, straightness;
  };
  auto grain = [](const Svbrdf& m) {
    at::Tensor l = (m.diffuse.mean(1, true) + 0.002).log();
    at::Tensor fine = (l - at::avg_pool2d(l, 9, 1, 4, false, false)).narrow(2, 8, 112);
    at::Tensor a = fine.narrow(3, 16, 64), b = fine.narrow(3, 48, 64);
    at::Tensor corr = (a * b).mean({1, 2, 3}) /
                      (a.square().mean({1, 2, 3}).sqrt() * b.square().mean({1, 2, 3}).sqrt());
    return Grain{fine.narrow(3, 8, 112).abs().mean().item<double>(), corr.mean().item<double>()};
  };
  const Grain f = grain(flat), r = grain(rift);
  EXPECT_GT(r.contrast, 1.5 * f.contrast) << r.contrast << " vs " << f.contrast;
  EXPECT_GT(r.straightness, 1.3 * f.straightness) << r.straightness << " vs " << f.straightness;
  // Versions 11 and 12 (the default) draw them; the generator's own range and older versions
  // draw nothing for it.
  EXPECT_EQ(make_material_generator("wood")->parameter("rift_chance").range.hi, 0.0);
  EXPECT_EQ(SynthConfig::for_version(10).overrides_for("wood").count("rift_chance"), 0u);
  const ParameterOverrides v11 = SynthConfig::for_version(11).overrides_for("wood");
  ASSERT_EQ(v11.count("rift_chance"), 1u);
  EXPECT_EQ(v11.at("rift_chance").lo, 0.5);
  EXPECT_EQ(SynthConfig::for_version(11).finish_levelling_share, 0.5);
}

TEST_F(MaterialsTest, RustyMetalMixesInADielectric) {
  auto g =
      make_material_generator("metal", {{"rust_chance", {1, 1}}, {"rust_coverage", {0.5, 0.5}}});
  at::Generator gen = make_cpu_generator(6);
  Svbrdf m = g->generate(4, 64, 64, gen);
  expect_valid_maps(m, "rusty metal");
  at::Tensor rusty = m.specular.mean(1) < 0.1;
  const double share = rusty.to(at::kFloat).mean().item<double>();
  EXPECT_GT(share, 0.1);
  EXPECT_LT(share, 0.9);
  // Where it is rusty, the diffuse albedo is no longer black.
  EXPECT_GT(m.diffuse.mean(1).masked_select(rusty).mean().item<double>(), 0.02);
}

TEST_F(MaterialsTest, MixingIsConvexAndKeepsNormalsUnit) {
  at::Generator gen = make_cpu_generator(8);
  Svbrdf a = make_material_generator("metal")->generate(3, 64, 64, gen);
  Svbrdf b = make_material_generator("fabric")->generate(3, 64, 64, gen);
  at::Tensor mask = random_mix_mask(3, 64, 64, gen);
  EXPECT_GE(mask.min().item<double>(), 0.0);
  EXPECT_LE(mask.max().item<double>(), 1.0);
  Svbrdf m = mix_materials(a, b, mask);
  expect_valid_maps(m, "mix");
  auto between = [](const at::Tensor& x, const at::Tensor& p, const at::Tensor& q) {
    return ((x >= at::minimum(p, q) - 1e-6) & (x <= at::maximum(p, q) + 1e-6)).all().item<bool>();
  };
  EXPECT_TRUE(between(m.diffuse, a.diffuse, b.diffuse));
  EXPECT_TRUE(between(m.roughness, a.roughness, b.roughness));
  EXPECT_TRUE(between(m.specular, a.specular, b.specular));
  // Mask 0 keeps a, mask 1 gives b.
  Svbrdf only_a = mix_materials(a, b, at::zeros_like(mask));
  EXPECT_TRUE(at::allclose(only_a.diffuse, a.diffuse));
  EXPECT_TRUE(at::allclose(only_a.normal, a.normal, 1e-5, 1e-5));
  Svbrdf only_b = mix_materials(a, b, at::ones_like(mask));
  EXPECT_TRUE(at::allclose(only_b.specular, b.specular));
}

}  // namespace
}  // namespace flashmat
