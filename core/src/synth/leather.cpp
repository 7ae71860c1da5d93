// Leather: pebbled grain (warped Voronoi cells with flat-topped domes and creases between
// them), folds and wrinkles, darker creases and slightly polished cell tops.
//
// | parameter    | range         | limits    | meaning                                        |
// |--------------|---------------|-----------|------------------------------------------------|
// | hue          | 0.02 .. 0.11  | 0 .. 1    | hue of natural leather (browns)                |
// | saturation   | 0.2 .. 0.75   | 0 .. 1    | saturation                                     |
// | albedo       | 0.015 .. 0.3  | 0 .. 0.95 | luminance (linear)                             |
// | dyed_chance  | 0.25          | 0 .. 1    | probability of a dyed leather of any hue       |
// | roughness    | 0.35 .. 0.75  | 0.02 .. 1 | roughness of the cell tops                     |
// | specular     | 0.035 .. 0.05 | 0 .. 0.1  | grey specular albedo                           |
// | relief_scale | 1.2 .. 3      | 0 .. 10   | multiplier on all relief                       |
// | grain_cells  | 14 .. 40      | 2 .. 100  | grain cells across the sample                  |
// | grain_depth  | 0.5 .. 1.5    | 0 .. 4    | depth of the creases between cells             |
// | wrinkle      | 0 .. 1        | 0 .. 3    | large folds and wrinkles                       |
// | crease_dark  | 0.1 .. 0.5    | 0 .. 1    | darkening in the creases                       |
#include "material_kit.h"

namespace flashmat::kit {
namespace {

std::vector<ParameterSpec> leather_specs() {
  return {
      {"hue", {0.02, 0.11}, {0, 1}, "hue of natural leather (browns)"},
      {"saturation", {0.2, 0.75}, {0, 1}, "saturation"},
      {"albedo", {0.015, 0.3}, {0, 0.95}, "luminance (linear)"},
      {"dyed_chance", {0.25, 0.25}, {0, 1}, "probability of a dyed leather of any hue"},
      {"roughness", {0.35, 0.75}, {0.02, 1}, "roughness of the cell tops"},
      {"specular", {0.035, 0.05}, {0, 0.1}, "grey specular albedo"},
      {"relief_scale",
       {1.2, 3},
       {0, 10},
       "multiplier on all relief (tilts as in artist materials)"},
      {"grain_cells", {14, 40}, {2, 100}, "grain cells across the sample"},
      {"grain_depth", {0.5, 1.5}, {0, 4}, "depth of the creases between cells"},
      {"wrinkle", {0, 1}, {0, 3}, "large folds and wrinkles"},
      {"crease_dark", {0.1, 0.5}, {0, 1}, "darkening in the creases"},
  };
}

Svbrdf leather(const Context& ctx) {
  at::Tensor dyed = ctx.chance(ctx.param("dyed_chance"));
  at::Tensor hue = at::lerp(ctx.param("hue"), ctx.uniform(0, 1), dyed);
  at::Tensor base = color(hue, ctx.param("saturation"), ctx.param("albedo"));
  at::Tensor cells_across = ctx.param("grain_cells");

  // Cells in a warped frame so they are irregular in size and shape.
  at::Tensor coords = ctx.frame(cells_across * 0.5, M_PI);
  at::Tensor warp = ctx.fbm({ctx.uniform_scalar(3, 6), 3, 0.5}, 2);
  noise::Cellular c = noise::cellular(coords + warp * 0.3, ctx.seeds(), 0.9);
  at::Tensor top = smoothstep(0.0, 0.35, c.f2 - c.f1);   // 0 in a crease, 1 on a top
  at::Tensor dome = (1.0 - c.f1 * c.f1).clamp_min(0.0);  // rounder cell centres
  const at::Tensor cell_size = 2.0 / cells_across;       // plane units
  at::Tensor height = (top * 0.7 + dome * 0.3) * cell_size * 0.05 * ctx.param("grain_depth");

  at::Tensor folds = ctx.fbm({ctx.uniform_scalar(2, 4), 5, 0.55, ctx.uniform_scalar(1, 3)});
  at::Tensor ridges = 1.0 - folds.abs();
  height = height + ridges * ctx.param("wrinkle") * 0.004;
  at::Tensor fine = ctx.fbm({ctx.uniform_scalar(60, 100), 2, 0.5});
  height = height + fine * 0.00015;

  at::Tensor mottle = ctx.fbm({ctx.uniform_scalar(2, 6), 5, 0.6});
  at::Tensor diffuse = vary(base, mottle, 0.15) * (1.0 + (c.id - 0.5) * 0.1);
  diffuse = diffuse * (1.0 - ctx.param("crease_dark") * (1.0 - top));
  at::Tensor rough = ctx.param("roughness") + 0.15 * (1.0 - top) - 0.05 * dome;
  return assemble(ctx, height, diffuse, rough, ctx.param("specular"));
}

}  // namespace

std::unique_ptr<MaterialGenerator> make_leather(const ParameterOverrides& overrides) {
  return std::make_unique<ProceduralMaterial>("leather", leather_specs(), overrides, leather);
}

}  // namespace flashmat::kit
