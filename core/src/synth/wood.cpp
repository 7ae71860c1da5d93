// Wood: flat-sawn boards. Growth rings are the distance from a slightly tilted, warped trunk
// axis (which gives the cathedral arches of real boards), with dark latewood bands, fibre
// streaks and pores along the grain, and optionally planks with their own ring pattern and
// colour separated by dark grooves.
//
// | parameter      | range         | limits    | meaning                                      |
// |----------------|---------------|-----------|----------------------------------------------|
// | hue            | 0.03 .. 0.1   | 0 .. 1    | hue (turns): yellowish to reddish browns     |
// | saturation     | 0.35 .. 0.75  | 0 .. 1    | saturation                                   |
// | albedo         | 0.04 .. 0.4   | 0 .. 0.95 | earlywood luminance (linear)                 |
// | ring_frequency | 4 .. 18       | 0.5 .. 60 | growth rings per plane unit                  |
// | ring_contrast  | 0.15 .. 0.6   | 0 .. 0.95 | latewood darkening                           |
// | ring_sharpness | 1.5 .. 5      | 1 .. 20   | how abruptly latewood turns into earlywood   |
// | grain          | 0.3 .. 1.6    | 0 .. 3    | fibre streaks and pores                      |
// | weathering     | 0 .. 1        | 0 .. 3    | raised latewood relief (weathered boards)    |
// | plank_chance   | 0.5           | 0 .. 1    | probability of a floor of planks             |
// | plank_width    | 0.25 .. 0.8   | 0.05 .. 4 | plank width (plane units)                    |
// | roughness      | 0.2 .. 0.75   | 0.02 .. 1 | varnished (low) to raw (high)                |
// | specular       | 0.035 .. 0.05 | 0 .. 0.1  | grey specular albedo                         |
// | relief_scale   | 3 .. 9        | 0 .. 10   | multiplier on all relief                     |
// | rift_chance    | 0             | 0 .. 1    | probability of a rift-sawn board (version 11) |
//
// Rift-sawn and quarter-sawn boards and veneers (furniture, doors, panelling) are cut across
// the rings, so their grain is dense straight parallel lines, and stain soaks into the
// latewood much more than the earlywood: long, high-contrast streaks. rift_chance is 0 by
// default, and then the generator draws nothing for it, so older versions' random streams
// are unchanged.
#include "material_kit.h"

namespace flashmat::kit {
namespace {

std::vector<ParameterSpec> wood_specs() {
  return {
      {"hue", {0.03, 0.1}, {0, 1}, "hue (turns): yellowish to reddish browns"},
      {"saturation", {0.35, 0.75}, {0, 1}, "saturation"},
      {"albedo", {0.04, 0.4}, {0, 0.95}, "earlywood luminance (linear)"},
      {"ring_frequency", {4, 18}, {0.5, 60}, "growth rings per plane unit"},
      {"ring_contrast", {0.15, 0.6}, {0, 0.95}, "latewood darkening"},
      {"ring_sharpness", {1.5, 5}, {1, 20}, "how abruptly latewood turns into earlywood"},
      {"grain", {0.3, 1.6}, {0, 3}, "fibre streaks and pores"},
      {"weathering", {0, 1}, {0, 3}, "raised latewood relief (weathered boards)"},
      {"plank_chance", {0.5, 0.5}, {0, 1}, "probability of a floor of planks"},
      {"plank_width", {0.25, 0.8}, {0.05, 4}, "plank width (plane units)"},
      {"roughness", {0.2, 0.75}, {0.02, 1}, "varnished (low) to raw (high)"},
      {"specular", {0.035, 0.05}, {0, 0.1}, "grey specular albedo"},
      {"relief_scale", {3, 9}, {0, 10}, "multiplier on all relief (tilts as in artist materials)"},
      {"rift_chance", {0, 0}, {0, 1}, "probability of a rift-sawn board: dense straight streaks"},
  };
}

Svbrdf wood(const Context& ctx) {
  at::Tensor base = color_param(ctx, "");
  at::Tensor coords = ctx.frame(at::ones({ctx.batch()}, ctx.options()), 0.05);  // grain along x

  // Planks: a brick-like grid of long boards, one board = 1 unit high.
  at::Tensor planked = ctx.chance(ctx.param("plank_chance"));
  at::Tensor width = ctx.param("plank_width");
  noise::TileGrid boards = noise::tile_grid(coords / width, ctx.uniform(3, 8).view({-1}),
                                            ctx.uniform(0.2, 0.8).view({-1}), ctx.seeds());
  at::Tensor board_id = boards.id * planked, board_id2 = boards.id2 * planked;

  // Rings around a trunk axis below the board; each plank is cut from elsewhere in the trunk.
  at::Tensor centre = ctx.uniform(-1.5, 1.5) + (board_id - 0.5) * 4.0;
  at::Tensor depth = ctx.uniform(0.15, 1.5) + board_id2 * 1.5;
  at::Tensor warp = ctx.fbm({ctx.uniform_scalar(1.5, 3), 4, 0.5, 3.0}) * ctx.uniform(0.01, 0.05);
  at::Tensor tilt = ctx.uniform(-0.25, 0.25);
  at::Tensor frequency = ctx.param("ring_frequency");
  // A rift-sawn board: the trunk axis far to one side, so the rings cross the board as
  // straight parallel lines, denser, with stained latewood and fibres (0 where not rift).
  at::Tensor rift_contrast = at::zeros({}, ctx.options()), rift_streaks = rift_contrast;
  if (ctx.material().parameter("rift_chance").range.hi > 0) {
    at::Tensor rift = ctx.chance(ctx.param("rift_chance"));
    centre = centre + rift * ctx.uniform(5, 8);
    frequency = frequency * (1 + rift * ctx.uniform(0.5, 2));
    rift_contrast = rift * ctx.uniform(0.5, 0.85);
    rift_streaks = rift * ctx.uniform(0.25, 0.6);
  }
  at::Tensor r = noise::ring_distance(coords, centre, depth, tilt, warp);
  at::Tensor phase = r * frequency;
  at::Tensor f = phase - at::floor(phase);
  at::Tensor late = f.pow(ctx.param("ring_sharpness"));  // dark just before each ring boundary

  // Fibres: long streaks along the grain; pores: short dark dashes.
  at::Tensor grain = ctx.param("grain");
  at::Tensor streaks = ctx.fbm({ctx.uniform_scalar(1, 3), 5, 0.65, ctx.uniform_scalar(20, 40)});
  at::Tensor pores_field = ctx.fbm({ctx.uniform_scalar(16, 32), 3, 0.5, 6.0});
  at::Tensor pores = smoothstep(1.5, 2.3, pores_field) * grain;
  at::Tensor fine = ctx.fbm({ctx.uniform_scalar(50, 90), 3, 0.5, 2.0});

  at::Tensor ring_contrast = at::maximum(ctx.param("ring_contrast"), rift_contrast);
  at::Tensor diffuse = base * (1.0 - ring_contrast * late);
  diffuse = vary(diffuse, streaks, grain * 0.12 + rift_streaks) * (1.0 - 0.5 * pores);
  diffuse = diffuse * at::exp((board_id - 0.5) * 0.4 * planked);

  at::Tensor height = streaks * grain * 0.0002 - pores * 0.0005 + fine * 0.00015 +
                      late * ctx.param("weathering") * 0.0012;
  at::Tensor rough = ctx.param("roughness") * (1.0 + 0.1 * late) + 0.1 * pores;

  // Grooves between planks: recessed, dark, rough.
  at::Tensor gap = smoothstep(ctx.uniform(0.006, 0.016), at::zeros({}, ctx.options()),
                              boards.edge_distance * width) *
                   planked;
  height = height - gap * 0.006;
  diffuse = diffuse * (1.0 - 0.75 * gap);
  rough = rough + (0.9 - rough) * gap;
  return assemble(ctx, height, diffuse, rough, ctx.param("specular"));
}

}  // namespace

std::unique_ptr<MaterialGenerator> make_wood(const ParameterOverrides& overrides) {
  return std::make_unique<ProceduralMaterial>("wood", wood_specs(), overrides, wood);
}

}  // namespace flashmat::kit
