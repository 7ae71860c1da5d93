// Fabric: woven cloth, two sets of round threads (plain, twill, basket or satin weave) with
// per-yarn colour variation, an optionally different weft colour, shadowed gaps, and fuzz.
//
// | parameter          | range        | limits    | meaning                                   |
// |--------------------|--------------|-----------|-------------------------------------------|
// | hue                | 0 .. 1       | 0 .. 1    | warp hue (turns)                          |
// | saturation         | 0 .. 0.8     | 0 .. 1    | warp saturation                           |
// | albedo             | 0.03 .. 0.65 | 0 .. 0.95 | warp luminance (linear)                   |
// | weft_color_chance  | 0.4          | 0 .. 1    | probability of a differently coloured weft|
// | threads            | 20 .. 64     | 4 .. 200  | threads across the sample                 |
// | gap                | 0.05 .. 0.3  | 0 .. 0.8  | open fraction between threads             |
// | relief             | 0.5 .. 1.2   | 0 .. 3    | thread height multiplier                  |
// | yarn_variation     | 0.05 .. 0.25 | 0 .. 1    | brightness variation between yarns        |
// | fuzz               | 0 .. 1       | 0 .. 3    | fibre fuzz (fine relief and colour noise) |
// | roughness          | 0.7 .. 1     | 0.02 .. 1 | roughness                                 |
// | specular           | 0.03 .. 0.05 | 0 .. 0.1  | grey specular albedo                      |
// | relief_scale       | 1 .. 1.5     | 0 .. 10   | multiplier on all relief                  |
#include "material_kit.h"

namespace flashmat::kit {
namespace {

std::vector<ParameterSpec> fabric_specs() {
  return {
      {"hue", {0, 1}, {0, 1}, "warp hue (turns)"},
      {"saturation", {0, 0.8}, {0, 1}, "warp saturation"},
      {"albedo", {0.03, 0.65}, {0, 0.95}, "warp luminance (linear)"},
      {"weft_color_chance", {0.4, 0.4}, {0, 1}, "probability of a differently coloured weft"},
      {"threads", {20, 64}, {4, 200}, "threads across the sample"},
      {"gap", {0.05, 0.3}, {0, 0.8}, "open fraction between threads"},
      {"relief", {0.5, 1.2}, {0, 3}, "thread height multiplier"},
      {"yarn_variation", {0.05, 0.25}, {0, 1}, "brightness variation between yarns"},
      {"fuzz", {0, 1}, {0, 3}, "fibre fuzz (fine relief and colour noise)"},
      {"roughness", {0.7, 1}, {0.02, 1}, "roughness"},
      {"specular", {0.03, 0.05}, {0, 0.1}, "grey specular albedo"},
      {"relief_scale",
       {1, 1.5},
       {0, 10},
       "multiplier on all relief (tilts as in artist materials)"},
  };
}

Svbrdf fabric_variant(int pattern, const Context& ctx) {
  at::Tensor warp_color = color_param(ctx, "");
  at::Tensor other = color(ctx.uniform(0, 1), ctx.uniform(0, 0.8), ctx.uniform(0.03, 0.65));
  at::Tensor weft_color = at::lerp(warp_color, other, ctx.chance(ctx.param("weft_color_chance")));
  at::Tensor threads = ctx.param("threads");

  at::Tensor coords = ctx.frame(threads * 0.5, 0.1);
  noise::Weave w =
      noise::weave(coords, noise::WeavePattern(pattern), ctx.scalar("gap"), ctx.seeds());
  at::Tensor pitch = 2.0 / threads;  // plane units
  at::Tensor fuzz = ctx.param("fuzz");
  at::Tensor fine = ctx.fbm({ctx.uniform_scalar(60, 120), 2, 0.6});
  at::Tensor height = w.height * pitch * 0.2 * ctx.param("relief") + fine * fuzz * 0.0002;

  at::Tensor yarn = 1.0 + (w.thread_id - 0.5) * 2.0 * ctx.param("yarn_variation");
  at::Tensor diffuse = at::lerp(weft_color, warp_color, w.warp) * yarn;
  diffuse = vary(diffuse, fine, fuzz * 0.08) * (0.6 + 0.4 * w.height);
  at::Tensor rough = ctx.param("roughness") - 0.05 * w.height;
  return assemble(ctx, height, diffuse, rough, ctx.param("specular"));
}

Svbrdf fabric(const Context& ctx) {
  return by_variant(ctx, {0.4, 0.3, 0.15, 0.15}, fabric_variant);
}

}  // namespace

std::unique_ptr<MaterialGenerator> make_fabric(const ParameterOverrides& overrides) {
  return std::make_unique<ProceduralMaterial>("fabric", fabric_specs(), overrides, fabric);
}

}  // namespace flashmat::kit
