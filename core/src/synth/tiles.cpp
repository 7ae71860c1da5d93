// Ceramic tiles: square, rectangular (subway, running bond) or mosaic tiles with a glossy
// glaze, rounded bevels, slight per-tile tilt and colour variation, and rough recessed grout.
//
// | parameter       | range         | limits    | meaning                                     |
// |-----------------|---------------|-----------|---------------------------------------------|
// | hue             | 0 .. 1        | 0 .. 1    | glaze hue (turns)                           |
// | saturation      | 0 .. 0.7      | 0 .. 1    | glaze saturation                            |
// | albedo          | 0.04 .. 0.8   | 0 .. 0.95 | glaze luminance (linear)                    |
// | tiles           | 2 .. 7        | 0.5 .. 40 | tile rows across the sample                 |
// | rect_chance     | 0.35          | 0 .. 1    | probability of rectangular tiles            |
// | bond_chance     | 0.4           | 0 .. 1    | probability of rows offset by half a tile   |
// | mosaic_chance   | 0.15          | 0 .. 1    | probability of a multicoloured mosaic       |
// | grout_width     | 0.02 .. 0.07  | 0 .. 0.3  | grout width (tile units)                    |
// | bevel           | 0.02 .. 0.1   | 0.005 .. 0.4 | rounded edge width (tile units)             |
// | tile_variation  | 0 .. 0.25     | 0 .. 1    | colour variation between tiles              |
// | tilt            | 0 .. 1        | 0 .. 3    | random tilt of each tile                    |
// | waviness        | 0 .. 1        | 0 .. 3    | waviness of the glaze                       |
// | roughness       | 0.04 .. 0.35  | 0.02 .. 1 | glaze roughness                             |
// | specular        | 0.04 .. 0.06  | 0 .. 0.1  | glaze specular albedo                       |
// | relief_scale    | 1 .. 2.5      | 0 .. 10   | multiplier on all relief                    |
// | grout_albedo    | 0.04 .. 0.6   | 0 .. 0.95 | grout luminance (linear)                    |
// | grout_roughness | 0.75 .. 1     | 0.02 .. 1 | grout roughness                             |
#include "material_kit.h"

namespace flashmat::kit {
namespace {

std::vector<ParameterSpec> tiles_specs() {
  return {
      {"hue", {0, 1}, {0, 1}, "glaze hue (turns)"},
      {"saturation", {0, 0.7}, {0, 1}, "glaze saturation"},
      {"albedo", {0.04, 0.8}, {0, 0.95}, "glaze luminance (linear)"},
      {"tiles", {2, 7}, {0.5, 40}, "tile rows across the sample"},
      {"rect_chance", {0.35, 0.35}, {0, 1}, "probability of rectangular tiles"},
      {"bond_chance", {0.4, 0.4}, {0, 1}, "probability of rows offset by half a tile"},
      {"mosaic_chance", {0.15, 0.15}, {0, 1}, "probability of a multicoloured mosaic"},
      {"grout_width", {0.02, 0.07}, {0, 0.3}, "grout width (tile units)"},
      {"bevel", {0.02, 0.1}, {0.005, 0.4}, "rounded edge width (tile units)"},
      {"tile_variation", {0, 0.25}, {0, 1}, "colour variation between tiles"},
      {"tilt", {0, 1}, {0, 3}, "random tilt of each tile"},
      {"waviness", {0, 1}, {0, 3}, "waviness of the glaze"},
      {"roughness", {0.04, 0.35}, {0.02, 1}, "glaze roughness"},
      {"specular", {0.04, 0.06}, {0, 0.1}, "glaze specular albedo"},
      {"relief_scale", {1, 2.5}, {0, 10}, "multiplier on all relief (tilts as in artist materials)"},
      {"grout_albedo", {0.04, 0.6}, {0, 0.95}, "grout luminance (linear)"},
      {"grout_roughness", {0.75, 1}, {0.02, 1}, "grout roughness"},
  };
}

Svbrdf tiles(const Context& ctx) {
  at::Tensor glaze = color_param(ctx, "");
  at::Tensor mosaic = ctx.chance(ctx.param("mosaic_chance"));
  at::Tensor rows = at::lerp(ctx.param("tiles"), ctx.uniform(10, 20), mosaic);
  at::Tensor rect = ctx.chance(ctx.param("rect_chance")) * (1.0 - mosaic);
  at::Tensor aspect = 1.0 + rect * ctx.uniform(0.5, 2.0);
  at::Tensor offset = ctx.chance(ctx.param("bond_chance")) * 0.5;
  // Mostly axis-aligned, as tiles are laid; sometimes diagonal.
  const double turn = ctx.uniform_scalar(0, 1) < 0.15 ? M_PI / 4 : 0.0;
  at::Tensor coords = noise::transform_coords(
      ctx.frame(rows * 0.5, 0.03), at::ones({ctx.batch()}, ctx.options()),
      at::full({ctx.batch()}, turn, ctx.options()), at::zeros({ctx.batch(), 2}, ctx.options()));
  noise::TileGrid grid =
      noise::tile_grid(coords, aspect.view({-1}), offset.view({-1}), ctx.seeds());
  const at::Tensor tile = 2.0 / rows;  // tile height in plane units

  // Profile: grout at the bottom, a quarter-round bevel up to the flat glazed top.
  at::Tensor half_grout = ctx.param("grout_width") * 0.5;
  at::Tensor bevel = ctx.param("bevel") * (1.0 - 0.5 * mosaic);
  at::Tensor t = ((grid.edge_distance - half_grout) / bevel).clamp(0.0, 1.0);
  at::Tensor top = (1.0 - (1.0 - t) * (1.0 - t)).sqrt();
  at::Tensor half_pixel = (1.0 / ctx.width()) / tile;  // in tile units, for anti-aliasing
  at::Tensor grout =
      smoothstep(half_grout + half_pixel, half_grout - half_pixel, grid.edge_distance);
  at::Tensor lu = grid.local.narrow(1, 0, 1) - 0.5, lv = grid.local.narrow(1, 1, 1) - 0.5;
  at::Tensor tilt = ((grid.id - 0.5) * lu * aspect + (grid.id2 - 0.5) * lv) * ctx.param("tilt");
  at::Tensor wave = ctx.fbm({ctx.uniform_scalar(2, 5), 4, 0.5}) * ctx.param("waviness");
  // Faces undulate and the glaze has a fine orange peel (artist tiles are never plane).
  at::Tensor height = (top * (1.0 + tilt) - 1.0) * tile * 0.03 + wave * 0.003 +
                      ctx.fbm({ctx.uniform_scalar(40, 80), 2, 0.5}) * 0.0004;

  at::Tensor variation = ctx.param("tile_variation") + mosaic * 0.4;
  at::Tensor per_tile = at::exp((grid.id - 0.5) * 2.0 * variation);
  at::Tensor mosaic_color = color(grid.id2 * ctx.uniform(0.1, 0.5) + ctx.uniform(0, 1),
                                  ctx.uniform(0.2, 0.7), ctx.uniform(0.05, 0.5) * per_tile);
  at::Tensor tile_color = at::lerp(glaze * per_tile, mosaic_color, mosaic);
  at::Tensor grout_color =
      vary(color(ctx.uniform(0.05, 0.12), ctx.uniform(0, 0.15), ctx.param("grout_albedo")),
           ctx.fbm({ctx.uniform_scalar(40, 80), 3, 0.5}), 0.15);
  at::Tensor diffuse = at::lerp(tile_color, grout_color, grout);
  at::Tensor rough = at::lerp(ctx.param("roughness") * (1.0 + 0.2 * wave.abs()),
                              ctx.param("grout_roughness").expand_as(grout), grout);
  at::Tensor spec =
      at::lerp(ctx.param("specular"), ctx.uniform(0.035, 0.045).expand_as(grout), grout);
  return assemble(ctx, height, diffuse, rough, spec);
}

}  // namespace

std::unique_ptr<MaterialGenerator> make_tiles(const ParameterOverrides& overrides) {
  return std::make_unique<ProceduralMaterial>("tiles", tiles_specs(), overrides, tiles);
}

}  // namespace flashmat::kit
