// Stone: four kinds. Rough natural stone (ridged relief, mottled colour, speckles), polished
// marble (veins from turbulent bands, low roughness, flat), cobbles and flagstones (Voronoi
// stones with per-stone colour and recessed rough mortar), and slate (layered terraces).
//
// | parameter          | range         | limits    | meaning                                  |
// |--------------------|---------------|-----------|------------------------------------------|
// | hue                | 0 .. 0.15     | 0 .. 1    | hue (turns): greys, ochres, reddish      |
// | saturation         | 0 .. 0.35     | 0 .. 1    | saturation                               |
// | albedo             | 0.05 .. 0.55  | 0 .. 0.95 | luminance (linear)                       |
// | mottle             | 0.1 .. 0.5    | 0 .. 2    | large-scale colour variation             |
// | speckle            | 0 .. 1        | 0 .. 1    | dark and light grains (granite)          |
// | relief             | 0.5 .. 1.5    | 0 .. 4    | height multiplier                        |
// | roughness          | 0.45 .. 0.9   | 0.02 .. 1 | roughness of unpolished stone            |
// | polished_roughness | 0.06 .. 0.3   | 0.02 .. 1 | roughness of polished marble             |
// | vein_contrast      | 0.3 .. 0.9    | 0 .. 1    | darkness of marble veins                 |
// | cells              | 3 .. 9        | 1 .. 40   | cobbles across the sample                |
// | mortar_width       | 0.03 .. 0.12  | 0 .. 0.5  | mortar width (cell units)                |
// | mortar_albedo      | 0.05 .. 0.45  | 0 .. 0.95 | mortar luminance (linear)                |
// | specular           | 0.035 .. 0.05 | 0 .. 0.1  | grey specular albedo                     |
// | relief_scale       | 1.5 .. 4      | 0 .. 10   | multiplier on all relief                 |
#include "material_kit.h"

namespace flashmat::kit {
namespace {

std::vector<ParameterSpec> stone_specs() {
  return {
      {"hue", {0, 0.15}, {0, 1}, "hue (turns): greys, ochres, reddish"},
      {"saturation", {0, 0.35}, {0, 1}, "saturation"},
      {"albedo", {0.05, 0.55}, {0, 0.95}, "luminance (linear)"},
      {"mottle", {0.1, 0.5}, {0, 2}, "large-scale colour variation"},
      {"speckle", {0, 1}, {0, 1}, "dark and light grains (granite)"},
      {"relief", {0.5, 1.5}, {0, 4}, "height multiplier"},
      {"roughness", {0.45, 0.9}, {0.02, 1}, "roughness of unpolished stone"},
      {"polished_roughness", {0.06, 0.3}, {0.02, 1}, "roughness of polished marble"},
      {"vein_contrast", {0.3, 0.9}, {0, 1}, "darkness of marble veins"},
      {"cells", {3, 9}, {1, 40}, "cobbles across the sample"},
      {"mortar_width", {0.03, 0.12}, {0, 0.5}, "mortar width (cell units)"},
      {"mortar_albedo", {0.05, 0.45}, {0, 0.95}, "mortar luminance (linear)"},
      {"specular", {0.035, 0.05}, {0, 0.1}, "grey specular albedo"},
      {"relief_scale",
       {1.5, 4},
       {0, 10},
       "multiplier on all relief (tilts as in artist materials)"},
  };
}

enum Kind { kRough, kMarble, kCobbles, kSlate };

Svbrdf stone_variant(int kind, const Context& ctx) {
  at::Tensor hue = ctx.param("hue"), sat = ctx.param("saturation"), lum = ctx.param("albedo");
  at::Tensor base = color(hue, sat, lum);
  at::Tensor second = color(hue + ctx.uniform(-0.04, 0.04), sat * ctx.uniform(0.3, 1.5),
                            lum * ctx.uniform(0.4, 1.4));
  at::Tensor mottle = ctx.fbm({ctx.uniform_scalar(2, 6), 6, 0.6});
  at::Tensor diffuse = at::lerp(base, second, smoothstep(-1.5, 1.5, mottle));
  diffuse = vary(diffuse, ctx.fbm({ctx.uniform_scalar(8, 20), 4, 0.6}), ctx.param("mottle") * 0.5);
  at::Tensor grains = ctx.fbm({ctx.uniform_scalar(60, 110), 2, 0.5});
  at::Tensor speckle = ctx.param("speckle");
  diffuse = diffuse * (1.0 - 0.7 * speckle * smoothstep(1.3, 1.8, grains)) *
            (1.0 + 0.8 * speckle * smoothstep(-1.5, -2.0, grains));
  at::Tensor relief = ctx.param("relief");
  at::Tensor rough = ctx.param("roughness") + 0.05 * mottle.clamp(-2, 2);
  at::Tensor fine = ctx.fbm({ctx.uniform_scalar(30, 70), 4, 0.55});
  at::Tensor height = fine * 0.0004 * relief;

  switch (kind) {
    case kRough: {
      at::Tensor ridged = 1.0 - ctx.fbm({ctx.uniform_scalar(3, 8), 6, 0.55}).abs();
      height = height + ridged * 0.003 * relief;
      break;
    }
    case kMarble: {
      at::Tensor coords = ctx.frame(ctx.uniform(1, 4), M_PI);
      at::Tensor turb = ctx.fbm({ctx.uniform_scalar(2, 4), 6, 0.6});
      // Veins: the zero crossings of turbulent bands, a wide soft one and a thin sharp one.
      at::Tensor bands = at::sin((coords.narrow(1, 0, 1) + turb * ctx.uniform(0.4, 1.0)) * M_PI);
      at::Tensor thin = at::sin((coords.narrow(1, 1, 1) * 2.3 + turb * 1.7) * M_PI);
      at::Tensor vein =
          at::maximum(smoothstep(0.35, 0.0, bands.abs()) * 0.6, smoothstep(0.08, 0.0, thin.abs()));
      at::Tensor light = color(hue, sat * 0.5, ctx.uniform(0.35, 0.8));
      at::Tensor dark = color(ctx.uniform(0, 1), ctx.uniform(0, 0.3), ctx.uniform(0.02, 0.15));
      diffuse = at::lerp(vary(light, mottle, 0.08), dark, vein * ctx.param("vein_contrast"));
      rough = ctx.param("polished_roughness");
      height = fine * 0.00005;
      break;
    }
    case kCobbles: {
      at::Tensor cells = ctx.param("cells");
      at::Tensor coords = ctx.frame(cells * 0.5, M_PI);
      at::Tensor warp = ctx.fbm({ctx.uniform_scalar(3, 6), 3, 0.5}, 2);
      noise::Cellular c = noise::cellular(coords + warp * 0.2, ctx.seeds(), 0.85);
      at::Tensor e = c.f2 - c.f1;
      at::Tensor mw = ctx.param("mortar_width");
      at::Tensor mortar = smoothstep(mw + 0.04, mw, e);
      at::Tensor dome = smoothstep(mw, mw + ctx.uniform(0.15, 0.6), e);
      at::Tensor size = 2.0 / cells;
      height = height + (dome * 0.04 + c.id * 0.01) * size * relief + fine * 0.0015 * relief;
      at::Tensor stones = diffuse * at::exp((c.id - 0.5) * 0.7);
      at::Tensor mortar_color =
          vary(color(ctx.uniform(0.05, 0.12), ctx.uniform(0, 0.2), ctx.param("mortar_albedo")),
               fine, 0.2);
      diffuse = at::lerp(stones, mortar_color, mortar);
      rough = at::lerp(rough, ctx.uniform(0.8, 1.0), mortar);
      break;
    }
    case kSlate: {
      at::Tensor layers = ctx.fbm({ctx.uniform_scalar(1.5, 4), 6, 0.5}) * ctx.uniform(2, 5);
      at::Tensor step = at::floor(layers);
      at::Tensor terrace = step + smoothstep(0.9, 1.0, layers - step);
      height = height + terrace * 0.0015 * relief;
      diffuse = diffuse * 0.6 * (1.0 + 0.08 * at::sin(step * 2.3));
      break;
    }
  }
  return assemble(ctx, height, diffuse, rough, ctx.param("specular"));
}

Svbrdf stone(const Context& ctx) { return by_variant(ctx, {0.35, 0.2, 0.3, 0.15}, stone_variant); }

}  // namespace

std::unique_ptr<MaterialGenerator> make_stone(const ParameterOverrides& overrides) {
  return std::make_unique<ProceduralMaterial>("stone", stone_specs(), overrides, stone);
}

}  // namespace flashmat::kit
