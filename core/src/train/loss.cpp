// The rendering loss; see loss.h.
#include "flashmat/train/loss.h"

#include <cmath>

#include "flashmat/base/error.h"

namespace flashmat {
namespace {

constexpr double kLogEps = 0.01;

at::Tensor log_l1(const at::Tensor& a, const at::Tensor& b) {
  return (log_radiance(a) - log_radiance(b)).abs().mean();
}

}  // namespace

at::Tensor log_radiance(const at::Tensor& r) { return (r + kLogEps).log(); }

at::Tensor sample_cosine_hemisphere(int64_t n, at::Generator& gen, double max_sin_sq) {
  if (n < 0 || !(max_sin_sq > 0.0 && max_sin_sq <= 1.0)) {
    throw Error(ErrorCode::kInvalidArgument, "hemisphere sampler: bad count or radius");
  }
  const auto opts = at::TensorOptions(at::kFloat);
  at::Tensor r_sq = at::rand({n}, gen, opts) * max_sin_sq;
  at::Tensor phi = at::rand({n}, gen, opts) * (2.0 * M_PI);
  at::Tensor r = r_sq.sqrt();
  at::Tensor z = (1.0 - r_sq).clamp_min(0.0).sqrt();
  return at::stack({r * phi.cos(), r * phi.sin(), z}, 1);
}

std::vector<LossScene> sample_loss_scenes(int64_t batch, const RenderingLossOptions& options,
                                          at::Generator& gen, const at::TensorOptions& tensor) {
  if (batch < 1 || options.diffuse_configs < 0 || options.specular_configs < 0 ||
      options.diffuse_configs + options.specular_configs < 1) {
    throw Error(ErrorCode::kInvalidArgument, "rendering loss needs a batch and >= 1 scene");
  }
  const auto cpu = at::TensorOptions(at::kFloat);
  std::vector<LossScene> scenes;
  for (int i = 0; i < options.diffuse_configs; ++i) {
    at::Tensor v = sample_cosine_hemisphere(batch, gen);
    at::Tensor l = sample_cosine_hemisphere(batch, gen);
    LossScene s;
    s.camera = {Emitter::Kind::kDirectional, v.to(tensor)};
    s.light = {{Emitter::Kind::kDirectional, l.to(tensor)}, at::full({batch, 1}, M_PI, tensor)};
    scenes.push_back(std::move(s));
  }
  const at::Tensor mirror = at::tensor({-1.0f, -1.0f, 1.0f}, cpu).view({1, 3});
  for (int i = 0; i < options.specular_configs; ++i) {
    at::Tensor v = sample_cosine_hemisphere(batch, gen);
    at::Tensor l = v * mirror;
    at::Tensor shift =
        at::cat({at::rand({batch, 2}, gen, cpu) * 2.0 - 1.0, at::zeros({batch, 1}, cpu)}, 1);
    at::Tensor dv = at::empty({batch, 1}, cpu).normal_(0.5, 0.75, gen).exp_();
    at::Tensor dl = at::empty({batch, 1}, cpu).normal_(0.5, 0.75, gen).exp_();
    LossScene s;
    s.camera = {Emitter::Kind::kPoint, (shift + v * dv).to(tensor)};
    s.light = {{Emitter::Kind::kPoint, (shift + l * dl).to(tensor)},
               (dl.square() * M_PI).to(tensor)};
    scenes.push_back(std::move(s));
  }
  return scenes;
}

at::Tensor render_scenes(const Svbrdf& maps, const std::vector<LossScene>& scenes) {
  std::vector<at::Tensor> out;
  out.reserve(scenes.size());
  for (const auto& s : scenes) out.push_back(render(maps, s.light, s.camera));
  return at::stack(out, 1);
}

at::Tensor rendering_loss(const Svbrdf& prediction, const Svbrdf& target,
                          const std::vector<LossScene>& scenes) {
  at::Tensor target_log;
  {
    at::NoGradGuard no_grad;  // the ground truth needs no gradient
    target_log = log_radiance(render_scenes(target, scenes));
  }
  return (log_radiance(render_scenes(prediction, scenes)) - target_log).abs().mean();
}

namespace {

// Near-black finishes hold holes and grain too: a smaller offset than the rendering's keeps
// their log ratios meaningful.
constexpr double kImprintLogEps = 0.002;

at::Tensor imprint_cells(const at::Tensor& m) {
  return at::adaptive_avg_pool2d(m, {kImprintCells, kImprintCells});
}

}  // namespace

at::Tensor imprint_loss(const Svbrdf& p, const Svbrdf& t) {
  // Cell means, with their own mean over the grid taken out.
  auto shape = [](const at::Tensor& cells) { return cells - cells.mean({2, 3}, true); };
  auto diffuse_shape = [&](const Svbrdf& m) {
    return shape((imprint_cells(m.diffuse) + kImprintLogEps).log());
  };
  auto roughness_shape = [&](const Svbrdf& m) { return shape(imprint_cells(m.roughness)); };
  at::Tensor diffuse_target, roughness_target;
  {
    at::NoGradGuard no_grad;
    diffuse_target = diffuse_shape(t);
    roughness_target = roughness_shape(t);
  }
  return (diffuse_shape(p) - diffuse_target).abs().mean() +
         (roughness_shape(p) - roughness_target).abs().mean();
}

at::Tensor grain_loss(const Svbrdf& p, const Svbrdf& t) {
  auto grain = [](const Svbrdf& m) {
    const at::Tensor x = (m.diffuse + kImprintLogEps).log();
    const at::Tensor cell_mean = at::upsample_nearest2d(imprint_cells(x), {x.size(2), x.size(3)});
    return imprint_cells((x - cell_mean).abs());
  };
  at::Tensor target;
  {
    at::NoGradGuard no_grad;
    target = grain(t);
  }
  return (grain(p) - target).abs().mean();
}

at::Tensor map_l1_loss(const Svbrdf& p, const Svbrdf& t) {
  auto l1 = [](const at::Tensor& a, const at::Tensor& b) { return (a - b).abs().mean(); };
  return l1(p.normal, t.normal) + log_l1(p.diffuse, t.diffuse) + l1(p.roughness, t.roughness) +
         log_l1(p.specular, t.specular);
}

std::vector<LossScene> sample_capture_view_scenes(int64_t batch, int configs, at::Generator& gen,
                                                  const at::TensorOptions& tensor) {
  // The capture camera, and point lights above the plane at 1-2.5 plane half-widths from its
  // centre, from overhead to grazing (sin^2 of the zenith angle up to 0.9): the range of
  // relighting a user asks of a captured material.
  const FlashGeometry geometry;
  std::vector<LossScene> scenes;
  for (int i = 0; i < configs; ++i) {
    at::Tensor dir = sample_cosine_hemisphere(batch, gen, 0.9);
    at::Tensor dist = at::rand({batch, 1}, gen, at::TensorOptions(at::kFloat)) * 1.5 + 1.0;
    LossScene s;
    s.camera = geometry.camera(batch, tensor);
    s.light = {{Emitter::Kind::kPoint, (dir * dist).to(tensor)}, (dist.square() * M_PI).to(tensor)};
    scenes.push_back(std::move(s));
  }
  return scenes;
}

at::Tensor training_loss(const Svbrdf& prediction, const Svbrdf& target,
                         const RenderingLossOptions& options, at::Generator& gen) {
  const auto tensor = prediction.diffuse.options().requires_grad(false);
  const auto scenes = sample_loss_scenes(prediction.batch(), options, gen, tensor);
  at::Tensor loss = rendering_loss(prediction, target, scenes);
  if (options.map_weight > 0) loss = loss + options.map_weight * map_l1_loss(prediction, target);
  if (options.normal_weight > 0) {
    loss = loss + options.normal_weight * (prediction.normal - target.normal).abs().mean();
  }
  if (options.diffuse_weight > 0)
    loss = loss + options.diffuse_weight * log_l1(prediction.diffuse, target.diffuse);
  if (options.specular_weight > 0)
    loss = loss + options.specular_weight * log_l1(prediction.specular, target.specular);
  if (options.imprint_weight > 0)
    loss = loss + options.imprint_weight * imprint_loss(prediction, target);
  if (options.grain_weight > 0) loss = loss + options.grain_weight * grain_loss(prediction, target);
  if (options.capture_view_configs > 0 && options.capture_view_weight > 0) {
    const auto views =
        sample_capture_view_scenes(prediction.batch(), options.capture_view_configs, gen, tensor);
    at::Tensor target_view;
    {
      at::NoGradGuard no_grad;
      target_view = render_scenes(target, views).clamp(0.0, 1.0);
    }
    at::Tensor view = render_scenes(prediction, views).clamp(0.0, 1.0);
    loss = loss + options.capture_view_weight * (view - target_view).abs().mean();
  }
  return loss;
}

}  // namespace flashmat
