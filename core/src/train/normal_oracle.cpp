#include "flashmat/train/normal_oracle.h"

#include <torch/optim/adam.h>
#include <cmath>

#include "flashmat/base/error.h"
#include "flashmat/render/render.h"
#include "flashmat/synth/noise.h"
#include "flashmat/train/loss.h"

namespace flashmat {

namespace {

constexpr int kLevels = 5;  // full resolution down to 1/16

// Fits heights to the ideal photos of `truth`'s maps; returns the fitted unit normals.
at::Tensor fit_normals(const Svbrdf& truth, const NormalOracleOptions& options) {
  const int64_t B = truth.batch(), H = truth.height(), W = truth.width();
  const at::TensorOptions o = truth.diffuse.options();
  const FlashGeometry geometry;
  const Camera camera = geometry.camera(B, o);
  std::vector<std::pair<Light, at::Tensor>> shots;  // light, log of the ideal photo under it
  {
    at::NoGradGuard no_grad;
    std::vector<Light> lights = {geometry.flash(B, o)};
    if (options.second_light) lights.push_back(evaluation_point_light(*options.second_light, B, o));
    for (const Light& light : lights)
      shots.emplace_back(light, log_radiance(render(truth, light, camera)));
  }
  std::vector<at::Tensor> levels;
  for (int k = 0; k < kLevels; ++k) {
    const int64_t s = int64_t(1) << k;
    levels.push_back(at::zeros({B, 1, std::max<int64_t>(1, H / s), std::max<int64_t>(1, W / s)}, o)
                         .requires_grad_(true));
  }
  torch::optim::Adam adam(levels, torch::optim::AdamOptions(options.learning_rate));
  auto height = [&] {
    at::Tensor h = levels[0];
    for (int k = 1; k < kLevels; ++k)
      h = h + at::upsample_bilinear2d(levels[k], {H, W}, /*align_corners=*/false);
    return h;
  };
  for (int step = 0; step < options.steps; ++step) {
    const double lr = options.learning_rate * 0.5 * (1 + std::cos(M_PI * step / options.steps));
    for (auto& group : adam.param_groups())
      static_cast<torch::optim::AdamOptions&>(group.options()).lr(lr);
    adam.zero_grad();
    const Svbrdf maps{noise::height_to_normal(height()), truth.diffuse, truth.roughness,
                      truth.specular};
    at::Tensor loss = at::zeros({}, o);
    for (const auto& [light, target] : shots)
      loss = loss + (log_radiance(render(maps, light, camera)) - target).abs().mean();
    loss.backward();
    adam.step();
  }
  at::NoGradGuard no_grad;
  return noise::height_to_normal(height()).detach();
}

}  // namespace

Svbrdf normal_oracle_maps(const EvalSet& set, const NormalOracleOptions& options) {
  if (!set.maps.diffuse.defined() || set.size() == 0)
    throw Error(ErrorCode::kInvalidArgument, "the normal oracle needs ground-truth maps");
  if (options.steps < 1 || options.steps > 5000 || options.batch < 1 ||
      !(options.learning_rate > 0) || (options.second_light && !((*options.second_light)[2] > 0)))
    throw Error(ErrorCode::kInvalidArgument,
                "normal oracle: steps in 1-5000, a batch and a learning rate > 0, and a second "
                "light above the plane");
  std::vector<at::Tensor> normals;
  for (int64_t start = 0; start < set.size(); start += options.batch) {
    const int64_t len = std::min(options.batch, set.size() - start);
    normals.push_back(fit_normals(set.maps.slice(start, len).to(at::kFloat), options));
  }
  const Svbrdf& t = set.maps;
  return {at::cat(normals, 0), t.diffuse, t.roughness, t.specular};
}

NormalObservability normal_observability(const EvalSet& set, const NormalOracleOptions& options) {
  NormalObservability out;
  auto add = [&](const std::string& name, Svbrdf maps) {
    out.rows.emplace_back(name, evaluate(replay_method(maps), set, options.batch));
    out.maps.push_back(std::move(maps));
  };
  const Svbrdf& t = set.maps;
  at::Tensor flat = at::zeros_like(t.normal);
  flat.narrow(1, 2, 1).fill_(1.0);
  add("flat normal (all else true)", {flat, t.diffuse, t.roughness, t.specular});
  NormalOracleOptions flash_only = options;
  flash_only.second_light.reset();
  add("oracle: height fitted to the flash photo (all else true)",
      normal_oracle_maps(set, flash_only));
  if (options.second_light)
    add("oracle: the same, and a second photo under an oblique light",
        normal_oracle_maps(set, options));
  return out;
}

}  // namespace flashmat
