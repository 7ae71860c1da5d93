// Ground: soil with pebbles, dried mud with cracks, rippled sand, asphalt, and gravel; rough
// and fairly dark, with occasional wet (darker, smoother) patches.
//
// | parameter   | range         | limits    | meaning                                         |
// |-------------|---------------|-----------|-------------------------------------------------|
// | hue         | 0.03 .. 0.12  | 0 .. 1    | hue (turns): browns, ochres                     |
// | saturation  | 0.1 .. 0.55   | 0 .. 1    | saturation                                      |
// | albedo      | 0.04 .. 0.35  | 0 .. 0.95 | luminance (linear)                              |
// | roughness   | 0.75 .. 1     | 0.02 .. 1 | roughness of dry ground                         |
// | relief      | 0.5 .. 1.5    | 0 .. 4    | height multiplier                               |
// | pebbles     | 0 .. 1        | 0 .. 1    | share of cells holding a pebble (soil)          |
// | pebble_size | 0.03 .. 0.12  | 0.01 .. 1 | pebble spacing (plane units)                    |
// | crack_cells | 3 .. 10       | 1 .. 40   | mud plates across the sample                    |
// | wet_chance  | 0.1           | 0 .. 1    | probability of wet patches                      |
// | specular    | 0.03 .. 0.05  | 0 .. 0.1  | grey specular albedo                            |
// | relief_scale| 2 .. 5        | 0 .. 10   | multiplier on all relief                        |
#include "material_kit.h"

namespace flashmat::kit {
namespace {

std::vector<ParameterSpec> ground_specs() {
  return {
      {"hue", {0.03, 0.12}, {0, 1}, "hue (turns): browns, ochres"},
      {"saturation", {0.1, 0.55}, {0, 1}, "saturation"},
      {"albedo", {0.04, 0.35}, {0, 0.95}, "luminance (linear)"},
      {"roughness", {0.75, 1}, {0.02, 1}, "roughness of dry ground"},
      {"relief", {0.5, 1.5}, {0, 4}, "height multiplier"},
      {"pebbles", {0, 1}, {0, 1}, "share of cells holding a pebble (soil)"},
      {"pebble_size", {0.03, 0.12}, {0.01, 1}, "pebble spacing (plane units)"},
      {"crack_cells", {3, 10}, {1, 40}, "mud plates across the sample"},
      {"wet_chance", {0.1, 0.1}, {0, 1}, "probability of wet patches"},
      {"specular", {0.03, 0.05}, {0, 0.1}, "grey specular albedo"},
      {"relief_scale", {2, 5}, {0, 10}, "multiplier on all relief (tilts as in artist materials)"},
  };
}

enum Kind { kSoil, kMud, kSand, kAsphalt, kGravel };

Svbrdf ground_variant(int kind, const Context& ctx) {
  at::Tensor hue = ctx.param("hue"), sat = ctx.param("saturation"), lum = ctx.param("albedo");
  at::Tensor relief = ctx.param("relief");
  at::Tensor rough = ctx.param("roughness");
  at::Tensor fine = ctx.fbm({ctx.uniform_scalar(50, 100), 3, 0.55});
  at::Tensor lumpy = ctx.fbm({ctx.uniform_scalar(4, 10), 6, 0.6});
  at::Tensor height = (lumpy * 0.002 + fine * 0.0004) * relief;
  at::Tensor diffuse = vary(color(hue, sat, lum), lumpy, 0.15);
  diffuse = vary(diffuse, fine, 0.1);

  switch (kind) {
    case kSoil:
    case kGravel: {
      const bool gravel = kind == kGravel;
      at::Tensor size = gravel ? ctx.uniform(0.06, 0.15) : ctx.param("pebble_size");
      at::Tensor coords = ctx.frame(1.0 / size, M_PI);
      noise::Cellular c = noise::cellular(coords, ctx.seeds(), 0.9);
      at::Tensor present =
          gravel ? at::ones_like(c.id) : (c.id < ctx.param("pebbles") * 0.7).to(at::kFloat);
      at::Tensor stone = noise::bumps(c, gravel ? 0.75 : 0.45) * present;
      at::Tensor pebble_color = color(ctx.uniform(0, 0.12) + c.id * 0.05, ctx.uniform(0, 0.3),
                                      ctx.uniform(0.05, 0.4) * at::exp((c.id - 0.5) * 1.2));
      height = height + stone.sqrt() * size * 0.15 * relief;
      at::Tensor cover = smoothstep(0.0, 0.25, stone);
      diffuse = at::lerp(diffuse * (gravel ? 0.4 : 1.0), pebble_color, cover);
      rough = at::lerp(rough, ctx.uniform(0.45, 0.75), cover);
      break;
    }
    case kMud: {
      at::Tensor coords = ctx.frame(ctx.param("crack_cells") * 0.5, M_PI);
      at::Tensor warp = ctx.fbm({ctx.uniform_scalar(3, 6), 3, 0.5}, 2);
      noise::Cellular c = noise::cellular(coords + warp * 0.3, ctx.seeds(), 0.9);
      at::Tensor e = c.f2 - c.f1;
      at::Tensor width = ctx.uniform(0.015, 0.05);
      at::Tensor crack = smoothstep(width, width * 0.3, e);
      at::Tensor curl = smoothstep(width, width + 0.3, e);
      height = height + (curl * 0.004 - crack * 0.004) * relief;
      diffuse = diffuse * ctx.uniform(1.0, 1.6) * (1.0 - 0.7 * crack);
      break;
    }
    case kSand: {
      at::Tensor coords = ctx.frame(ctx.uniform(3, 8), M_PI);
      at::Tensor bend = ctx.fbm({ctx.uniform_scalar(1.5, 3), 4, 0.5});
      at::Tensor phase = coords.narrow(1, 1, 1) + bend * 0.4;
      at::Tensor t = phase - at::floor(phase);
      at::Tensor ripple = at::minimum(t * (1.0 / 0.7), (1.0 - t) * (1.0 / 0.3));  // asymmetric
      height = fine * 0.0003 + ripple * ctx.uniform(0.0, 0.006) * relief;
      diffuse = (diffuse * ctx.uniform(1.2, 2.2)).clamp_max(0.7);
      break;
    }
    case kAsphalt: {
      at::Tensor coords = ctx.frame(ctx.uniform(25, 60), M_PI);
      noise::Cellular c = noise::cellular(coords, ctx.seeds(), 0.9);
      at::Tensor stone = noise::bumps(c, 0.7);
      at::Tensor grey = color(hue, sat * 0.15, ctx.uniform(0.03, 0.12));
      diffuse = vary(grey, (c.id - 0.5) * 2.0 + fine * 0.3, ctx.uniform(0.2, 0.6)) *
                (0.6 + 0.4 * smoothstep(0.0, 0.3, stone));
      height = stone * 0.0015 * relief + fine * 0.0003;
      break;
    }
  }
  // Wet patches: darker, much smoother, slightly filled.
  at::Tensor wet = ctx.chance(ctx.param("wet_chance")) *
                   smoothstep(0.3, 1.0, ctx.fbm({ctx.uniform_scalar(2, 4), 4, 0.5}));
  diffuse = diffuse * (1.0 - 0.5 * wet);
  rough = rough + (0.15 - rough) * wet;
  return assemble(ctx, height, diffuse, rough, ctx.param("specular"));
}

Svbrdf ground(const Context& ctx) {
  return by_variant(ctx, {0.3, 0.2, 0.2, 0.2, 0.1}, ground_variant);
}

}  // namespace

std::unique_ptr<MaterialGenerator> make_ground(const ParameterOverrides& overrides) {
  return std::make_unique<ProceduralMaterial>("ground", ground_specs(), overrides, ground);
}

}  // namespace flashmat::kit
