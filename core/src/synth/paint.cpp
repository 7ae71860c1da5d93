// Paint: a dielectric paint layer with brush strokes or orange-peel relief, optionally chipped
// (revealing a rougher, greyish substrate behind a sharp step) and dirty.
//
// | parameter        | range        | limits   | meaning                                      |
// |------------------|--------------|----------|----------------------------------------------|
// | hue              | 0 .. 1       | 0 .. 1   | paint hue (turns)                            |
// | saturation       | 0 .. 0.85    | 0 .. 1   | paint saturation                             |
// | albedo           | 0.04 .. 0.75 | 0 .. 0.95| paint luminance (linear)                     |
// | roughness        | 0.15 .. 0.8  | 0.02 .. 1| gloss (low) to matte (high)                  |
// | specular         | 0.035 .. 0.05| 0 .. 0.1 | grey specular albedo                         |
// | relief_scale     | 1 .. 3       | 0 .. 10  | multiplier on all relief                     |
// | brush            | 0 .. 1       | 0 .. 3   | brush-stroke relief                          |
// | orange_peel      | 0 .. 1       | 0 .. 3   | fine bumpy relief of sprayed paint           |
// | chip_chance      | 0.35         | 0 .. 1   | probability that a sample is chipped         |
// | chip_coverage    | 0.05 .. 0.4  | 0 .. 0.9 | chipped fraction of a chipped sample         |
// | substrate_albedo | 0.05 .. 0.4  | 0 .. 0.9 | luminance of what is under the paint         |
// | dirt             | 0 .. 0.6     | 0 .. 1   | darkening and roughening by dirt             |
#include "material_kit.h"

namespace flashmat::kit {
namespace {

std::vector<ParameterSpec> paint_specs() {
  return {
      {"hue", {0, 1}, {0, 1}, "paint hue (turns)"},
      {"saturation", {0, 0.85}, {0, 1}, "paint saturation"},
      {"albedo", {0.04, 0.75}, {0, 0.95}, "paint luminance (linear)"},
      {"roughness", {0.15, 0.8}, {0.02, 1}, "gloss (low) to matte (high)"},
      {"specular", {0.035, 0.05}, {0, 0.1}, "grey specular albedo"},
      {"relief_scale", {1, 3}, {0, 10}, "multiplier on all relief (tilts as in artist materials)"},
      {"brush", {0, 1}, {0, 3}, "brush-stroke relief"},
      {"orange_peel", {0, 1}, {0, 3}, "fine bumpy relief of sprayed paint"},
      {"chip_chance", {0.35, 0.35}, {0, 1}, "probability that a sample is chipped"},
      {"chip_coverage", {0.05, 0.4}, {0, 0.9}, "chipped fraction of a chipped sample"},
      {"substrate_albedo", {0.05, 0.4}, {0, 0.9}, "luminance of what is under the paint"},
      {"dirt", {0, 0.6}, {0, 1}, "darkening and roughening by dirt"},
  };
}

Svbrdf paint(const Context& ctx) {
  at::Tensor base = color_param(ctx, "");
  at::Tensor rough = ctx.param("roughness");
  at::Tensor spec = ctx.param("specular");
  at::Tensor brush = ctx.param("brush"), peel = ctx.param("orange_peel");

  // Strokes: long streaks along x (the dihedral augmentation turns them).
  at::Tensor strokes = ctx.fbm({ctx.uniform_scalar(2, 5), 6, 0.6, ctx.uniform_scalar(6, 14)});
  at::Tensor bumps = ctx.fbm({ctx.uniform_scalar(20, 40), 3, 0.5});
  at::Tensor height = brush * strokes * 0.0012 + peel * bumps * 0.0005;
  at::Tensor diffuse = vary(base, strokes, brush * 0.04);
  rough = rough * at::exp(strokes * brush * 0.08);

  // Chips: thresholding a standardised field at its (1 - coverage) quantile.
  at::Tensor chipped = ctx.chance(ctx.param("chip_chance"));
  at::Tensor coverage = (ctx.param("chip_coverage") * chipped).clamp_min(1e-4);
  at::Tensor threshold = at::erfinv(1.0 - 2.0 * coverage) * M_SQRT2;
  at::Tensor field = ctx.fbm({ctx.uniform_scalar(3, 7), 6, 0.6});
  at::Tensor chip = smoothstep(threshold, threshold + 0.06, field) * chipped;
  at::Tensor sub_color =
      color(ctx.uniform(0.04, 0.12), ctx.uniform(0, 0.3), ctx.param("substrate_albedo"));
  at::Tensor sub_rough = ctx.uniform(0.5, 0.9);
  at::Tensor grit = ctx.fbm({ctx.uniform_scalar(30, 60), 3, 0.6});
  at::Tensor sub_diffuse = vary(sub_color, grit, 0.15);
  height = at::lerp(height, grit * 0.0003 - 0.003, chip);
  diffuse = at::lerp(diffuse, sub_diffuse, chip);
  rough = at::lerp(rough, sub_rough, chip);

  at::Tensor dirt = ctx.param("dirt") * smoothstep(0.0, 2.0, ctx.fbm({3, 5, 0.55}));
  diffuse = diffuse * (1.0 - 0.6 * dirt);
  rough = rough + (1.0 - rough) * 0.5 * dirt;
  return assemble(ctx, height, diffuse, rough, spec);
}

}  // namespace

std::unique_ptr<MaterialGenerator> make_paint(const ParameterOverrides& overrides) {
  return std::make_unique<ProceduralMaterial>("paint", paint_specs(), overrides, paint);
}

}  // namespace flashmat::kit
