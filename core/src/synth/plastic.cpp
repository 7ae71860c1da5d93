// Plastic: a uniformly coloured, often saturated dielectric with one of five surface textures
// (smooth, stippled, raised dots, ribs, leather-like grain) and scratches.
//
// | parameter    | range        | limits    | meaning                                         |
// |--------------|--------------|-----------|-------------------------------------------------|
// | hue          | 0 .. 1       | 0 .. 1    | colour hue (turns)                              |
// | saturation   | 0.15 .. 1    | 0 .. 1    | colour saturation                               |
// | albedo       | 0.02 .. 0.6  | 0 .. 0.95 | luminance (linear)                              |
// | roughness    | 0.05 .. 0.55 | 0.02 .. 1 | glossy to satin                                 |
// | specular     | 0.04 .. 0.05 | 0 .. 0.1  | grey specular albedo                            |
// | relief_scale | 0.8 .. 2     | 0 .. 10   | multiplier on all relief                        |
// | relief       | 0.4 .. 1.2   | 0 .. 3    | height multiplier of the texture                |
// | feature_size | 0.03 .. 0.12 | 0.01 .. 1 | spacing of dots, ribs and grain (plane units)   |
// | scratch      | 0 .. 1       | 0 .. 3    | scratches (rougher, slightly recessed lines)    |
#include "material_kit.h"

namespace flashmat::kit {
namespace {

std::vector<ParameterSpec> plastic_specs() {
  return {
      {"hue", {0, 1}, {0, 1}, "colour hue (turns)"},
      {"saturation", {0.15, 1}, {0, 1}, "colour saturation"},
      {"albedo", {0.02, 0.6}, {0, 0.95}, "luminance (linear)"},
      {"roughness", {0.05, 0.55}, {0.02, 1}, "glossy to satin"},
      {"specular", {0.04, 0.05}, {0, 0.1}, "grey specular albedo"},
      {"relief_scale",
       {0.8, 2},
       {0, 10},
       "multiplier on all relief (tilts as in artist materials)"},
      {"relief", {0.4, 1.2}, {0, 3}, "height multiplier of the texture"},
      {"feature_size", {0.03, 0.12}, {0.01, 1}, "spacing of dots, ribs and grain (plane units)"},
      {"scratch", {0, 1}, {0, 3}, "scratches (rougher, slightly recessed lines)"},
  };
}

enum Texture { kSmooth, kStipple, kDots, kRibs, kGrain };

Svbrdf plastic_variant(int texture, const Context& ctx) {
  at::Tensor base = color_param(ctx, "");
  at::Tensor rough = ctx.param("roughness");
  at::Tensor relief = ctx.param("relief");
  at::Tensor size = ctx.param("feature_size");
  at::Tensor coords = ctx.frame(1.0 / size, M_PI);
  at::Tensor height = ctx.fbm({ctx.uniform_scalar(8, 24), 4, 0.5}) * 0.00015;
  switch (texture) {
    case kSmooth:
      break;
    case kStipple: {
      at::Tensor f = ctx.fbm({ctx.uniform_scalar(40, 80), 3, 0.55});
      height = height + relief * f * 0.001;
      rough = rough + 0.1;
      break;
    }
    case kDots: {  // a regular grid of round raised dots (anti-slip mats, keyboards)
      noise::Cellular c = noise::cellular(coords, ctx.seeds(), 0.0);
      at::Tensor dot = smoothstep(0.36, 0.28, c.f1);
      height = height + relief * size * 0.08 * dot;
      break;
    }
    case kRibs: {
      at::Tensor v = coords.narrow(1, 1, 1);
      at::Tensor t = v - at::floor(v);
      height =
          height + relief * size * 0.06 * smoothstep(0.15, 0.35, t) * smoothstep(0.85, 0.65, t);
      break;
    }
    case kGrain: {  // moulded leather-look grain (dashboards, cases)
      noise::Cellular c = noise::cellular(coords * 2.0, ctx.seeds(), 0.9);
      height = height + relief * size * 0.02 * smoothstep(0.0, 0.3, c.f2 - c.f1);
      rough = rough + 0.15;
      break;
    }
  }
  at::Tensor marks =
      noise::scratches({ctx.batch(), 1, ctx.height(), ctx.width(), ctx.options()},
                       {int(ctx.uniform_scalar(5, 60)), 0.02, 0.4, 0, M_PI, 1}, ctx.gen()) *
      ctx.param("scratch");
  height = height - marks * 0.0008;
  rough = rough + (0.7 - rough) * marks.clamp_max(1.0);
  at::Tensor diffuse = vary(base, ctx.fbm({3, 3, 0.5}), 0.02) * (1.0 + 0.15 * marks);
  return assemble(ctx, height, diffuse, rough, ctx.param("specular"));
}

Svbrdf plastic(const Context& ctx) {
  return by_variant(ctx, {0.2, 0.3, 0.15, 0.15, 0.2}, plastic_variant);
}

}  // namespace

std::unique_ptr<MaterialGenerator> make_plastic(const ParameterOverrides& overrides) {
  return std::make_unique<ProceduralMaterial>("plastic", plastic_specs(), overrides, plastic);
}

}  // namespace flashmat::kit
