// Metal: bright grey or coloured specular with a near-black diffuse albedo, in one of five
// finishes (brushed, hammered, tread plate, polished, sand-blasted), scratched, and sometimes
// partly rusted (rust is a rough dielectric: orange-brown diffuse, specular 0.04).
//
// | parameter       | range         | limits    | meaning                                     |
// |-----------------|---------------|-----------|---------------------------------------------|
// | reflectance     | 0.55 .. 0.95  | 0.5 .. 1  | specular luminance of the clean metal       |
// | tint_chance     | 0.35          | 0 .. 1    | probability of a coloured metal             |
// | tint_hue        | 0.03 .. 0.13  | 0 .. 1    | hue of coloured metals (copper .. gold)     |
// | tint_saturation | 0.2 .. 0.5    | 0 .. 1    | saturation of coloured metals               |
// | roughness       | 0.12 .. 0.6   | 0.02 .. 1 | roughness of the finish                     |
// | diffuse         | 0 .. 0.02     | 0 .. 0.05 | diffuse albedo of the clean metal           |
// | relief_scale    | 1.5 .. 4      | 0 .. 10   | multiplier on all relief                    |
// | scratch         | 0 .. 1        | 0 .. 3    | scratches                                   |
// | rust_chance     | 0.25          | 0 .. 1    | probability that a sample is rusty          |
// | rust_coverage   | 0.05 .. 0.6   | 0 .. 1    | rusted fraction of a rusty sample           |
// | rust_hue        | 0.02 .. 0.08  | 0 .. 1    | rust hue                                    |
// | rust_albedo     | 0.03 .. 0.2   | 0 .. 0.9  | rust luminance (linear)                     |
#include "material_kit.h"

namespace flashmat::kit {
namespace {

std::vector<ParameterSpec> metal_specs() {
  return {
      {"reflectance", {0.55, 0.95}, {0.5, 1}, "specular luminance of the clean metal"},
      {"tint_chance", {0.35, 0.35}, {0, 1}, "probability of a coloured metal"},
      {"tint_hue", {0.03, 0.13}, {0, 1}, "hue of coloured metals (copper .. gold)"},
      {"tint_saturation", {0.2, 0.5}, {0, 1}, "saturation of coloured metals"},
      {"roughness", {0.12, 0.6}, {0.02, 1}, "roughness of the finish"},
      {"diffuse", {0, 0.02}, {0, 0.05}, "diffuse albedo of the clean metal"},
      {"relief_scale",
       {1.5, 4},
       {0, 10},
       "multiplier on all relief (tilts as in artist materials)"},
      {"scratch", {0, 1}, {0, 3}, "scratches"},
      {"rust_chance", {0.25, 0.25}, {0, 1}, "probability that a sample is rusty"},
      {"rust_coverage", {0.05, 0.6}, {0, 1}, "rusted fraction of a rusty sample"},
      {"rust_hue", {0.02, 0.08}, {0, 1}, "rust hue"},
      {"rust_albedo", {0.03, 0.2}, {0, 0.9}, "rust luminance (linear)"},
  };
}

enum Finish { kBrushed, kHammered, kTreadPlate, kPolished, kBlasted };

Svbrdf metal_variant(int finish, const Context& ctx) {
  at::Tensor tinted = ctx.chance(ctx.param("tint_chance"));
  at::Tensor hue = at::lerp(ctx.uniform(0, 1), ctx.param("tint_hue"), tinted);
  at::Tensor sat = at::lerp(ctx.uniform(0, 0.06), ctx.param("tint_saturation"), tinted);
  at::Tensor spec = color(hue, sat, ctx.param("reflectance"));
  // Keep the channel mean >= 0.5 even for saturated golds (their blue channel is low).
  spec = (spec * (0.52 / spec.mean(1, true)).clamp_min(1.0)).clamp_max(1.0);
  at::Tensor rough = ctx.param("roughness");
  at::Tensor height = ctx.fbm({ctx.uniform_scalar(20, 50), 3, 0.5}) * 0.00018;

  switch (finish) {
    case kBrushed: {
      at::Tensor streaks = ctx.fbm({ctx.uniform_scalar(1, 3), 5, 0.7, ctx.uniform_scalar(40, 80)});
      rough = rough * at::exp(streaks * 0.12);
      height = height + streaks * 0.00015;
      break;
    }
    case kHammered: {
      at::Tensor n = ctx.uniform(3, 8);  // dimples per plane unit
      noise::Cellular c = noise::cellular(ctx.frame(n, M_PI), ctx.seeds(), 0.8);
      height = height - noise::bumps(c, 0.9) * ctx.uniform(0.04, 0.1) / n;
      break;
    }
    case kTreadPlate: {  // raised bars at alternating +-45 degrees on a square grid
      at::Tensor n = ctx.uniform(3, 7);
      at::Tensor coords = ctx.frame(n, 0.1);
      at::Tensor cu = coords.narrow(1, 0, 1), cv = coords.narrow(1, 1, 1);
      at::Tensor iu = at::floor(cu), iv = at::floor(cv);
      at::Tensor x = cu - iu - 0.5, y = cv - iv - 0.5;
      at::Tensor flip = at::remainder(iu + iv, 2.0) * 2.0 - 1.0;
      at::Tensor a = (x + flip * y) * M_SQRT1_2, b = (x - flip * y) * M_SQRT1_2;
      at::Tensor e = (a * a) * (1.0 / (0.33 * 0.33)) + (b * b) * (1.0 / (0.07 * 0.07));
      height = height + smoothstep(1.2, 0.8, e) * (0.012 / n);
      break;
    }
    case kPolished:
      rough = rough * 0.35;
      break;
    case kBlasted: {
      height = height + ctx.fbm({ctx.uniform_scalar(60, 120), 2, 0.6}) * 0.00025;
      rough = rough * 0.5 + 0.3;
      break;
    }
  }
  at::Tensor marks =
      noise::scratches({ctx.batch(), 1, ctx.height(), ctx.width(), ctx.options()},
                       {int(ctx.uniform_scalar(10, 80)), 0.02, 0.5, 0, M_PI, 1}, ctx.gen()) *
      ctx.param("scratch");
  height = height - marks * 0.0005;
  rough = rough + (ctx.uniform(0.3, 0.6) - rough) * marks.clamp_max(1.0) * 0.7;
  at::Tensor diffuse = ctx.param("diffuse").expand({-1, 3, 1, 1});

  // Rust: a rough dielectric layer over part of the surface.
  at::Tensor rusty = ctx.chance(ctx.param("rust_chance"));
  at::Tensor coverage = (ctx.param("rust_coverage") * rusty).clamp_min(1e-4);
  at::Tensor threshold = at::erfinv(1.0 - 2.0 * coverage) * M_SQRT2;
  at::Tensor field = ctx.fbm({ctx.uniform_scalar(2, 6), 6, 0.65});
  at::Tensor rust = smoothstep(threshold - 0.1, threshold + 0.25, field) * rusty;
  at::Tensor crust = ctx.fbm({ctx.uniform_scalar(30, 70), 4, 0.6});
  at::Tensor rust_color = vary(
      color(ctx.param("rust_hue"), ctx.uniform(0.55, 0.85), ctx.param("rust_albedo")), crust, 0.3);
  height = height + rust * (0.0015 + crust * 0.0004);
  diffuse = diffuse + (rust_color - diffuse) * rust;
  spec = spec + (0.04 - spec) * rust;
  rough = rough + (ctx.uniform(0.8, 1.0) - rough) * rust;
  return assemble(ctx, height, diffuse, rough, spec);
}

Svbrdf metal(const Context& ctx) {
  return by_variant(ctx, {0.3, 0.2, 0.1, 0.15, 0.25}, metal_variant);
}

}  // namespace

std::unique_ptr<MaterialGenerator> make_metal(const ParameterOverrides& overrides) {
  return std::make_unique<ProceduralMaterial>("metal", metal_specs(), overrides, metal);
}

}  // namespace flashmat::kit
