#include "flashmat/train/normal_oracle.h"

#include <torch/optim/adam.h>
#include <cmath>

#include "flashmat/base/error.h"
#include "flashmat/render/render.h"

namespace flashmat {

namespace {

constexpr int kLevels = 5;  // full resolution down to 1/16

// Unit normals from heights [B,1,H,W] (plane units; texels 2/W wide), as noise.h's
// height_to_normal computes them, written with differentiable ops.
at::Tensor normals_of(const at::Tensor& h) {
  const int64_t H = h.size(2), W = h.size(3);
  at::Tensor p = at::replication_pad2d(h, {1, 1, 1, 1});
  at::Tensor sx =
      (p.narrow(2, 1, H).narrow(3, 2, W) - p.narrow(2, 1, H).narrow(3, 0, W)) * (W / 4.0);
  at::Tensor sy =
      (p.narrow(2, 0, H).narrow(3, 1, W) - p.narrow(2, 2, H).narrow(3, 1, W)) * (H / 4.0);
  at::Tensor inv = (sx * sx + sy * sy + 1.0).rsqrt();
  return at::cat({-sx * inv, -sy * inv, inv}, 1);
}

at::Tensor log_radiance(const at::Tensor& r) { return (r + 0.01).log(); }

Light point_light(const std::vector<double>& p, int64_t batch, const at::TensorOptions& o) {
  const double d2 = p[0] * p[0] + p[1] * p[1] + p[2] * p[2];
  return {
      {Emitter::Kind::kPoint, at::tensor({p[0], p[1], p[2]}, o).view({1, 3}).expand({batch, 3})},
      at::full({batch, 1}, M_PI * d2, o)};
}

// Fits heights to the ideal photos of `truth`'s maps; returns the fitted unit normals.
at::Tensor fit_normals(const Svbrdf& truth, const NormalOracleOptions& options) {
  const int64_t B = truth.batch(), H = truth.height(), W = truth.width();
  const at::TensorOptions o = truth.diffuse.options();
  const FlashGeometry geometry;
  std::vector<std::pair<Light, at::Tensor>> shots;  // light, log of the ideal photo under it
  {
    at::NoGradGuard no_grad;
    const Light flash = geometry.flash(B, o);
    shots.emplace_back(flash, log_radiance(render(truth, flash, geometry.camera(B, o))));
    if (!options.second_light.empty()) {
      const Light second = point_light(options.second_light, B, o);
      shots.emplace_back(second, log_radiance(render(truth, second, geometry.camera(B, o))));
    }
  }
  std::vector<at::Tensor> levels;
  for (int k = 0; k < kLevels; ++k) {
    const int64_t s = int64_t(1) << k;
    levels.push_back(at::zeros({B, 1, std::max<int64_t>(1, H / s), std::max<int64_t>(1, W / s)}, o)
                         .requires_grad_(true));
  }
  torch::optim::Adam adam(levels, torch::optim::AdamOptions(options.learning_rate));
  const Camera camera = geometry.camera(B, o);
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
    const Svbrdf maps{normals_of(height()), truth.diffuse, truth.roughness, truth.specular};
    at::Tensor loss = at::zeros({}, o);
    for (const auto& [light, target] : shots)
      loss = loss + (log_radiance(render(maps, light, camera)) - target).abs().mean();
    loss.backward();
    adam.step();
  }
  at::NoGradGuard no_grad;
  return normals_of(height()).detach();
}

}  // namespace

Svbrdf normal_oracle_maps(const EvalSet& set, const NormalOracleOptions& options) {
  if (!set.maps.diffuse.defined() || set.size() == 0)
    throw Error(ErrorCode::kInvalidArgument, "the normal oracle needs ground-truth maps");
  if (options.steps < 1 || options.steps > 5000 || options.batch < 1 ||
      !(options.learning_rate > 0) ||
      (!options.second_light.empty() &&
       (options.second_light.size() != 3 || !(options.second_light[2] > 0))))
    throw Error(ErrorCode::kInvalidArgument,
                "normal oracle: steps in 1-5000, a batch and a learning rate > 0, and a second "
                "light of 3 coordinates above the plane");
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
  flash_only.second_light.clear();
  add("oracle: height fitted to the flash photo (all else true)",
      normal_oracle_maps(set, flash_only));
  if (!options.second_light.empty())
    add("oracle: the same, and a second photo under an oblique light",
        normal_oracle_maps(set, options));
  return out;
}

}  // namespace flashmat
