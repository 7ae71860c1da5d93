// End-to-end learning check: a tiny network overfits one batch under the rendering loss.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "flashmat/model/network.h"
#include "flashmat/render/render.h"
#include "flashmat/synth/synth.h"
#include "flashmat/train/loss.h"

namespace flashmat {
namespace {

// Two 32x32 materials with structure in every map.
Svbrdf target_maps() {
  auto y = torch::linspace(-1, 1, 32).view({1, 1, 32, 1}).expand({2, 1, 32, 32});
  auto x = torch::linspace(-1, 1, 32).view({1, 1, 1, 32}).expand({2, 1, 32, 32});
  auto sign = torch::tensor({1.0f, -1.0f}).view({2, 1, 1, 1});
  auto nx = 0.3 * torch::sin(3 * x) * sign, ny = 0.2 * torch::cos(2 * y);
  auto n = torch::cat({nx, ny, torch::ones_like(nx)}, 1);
  Svbrdf m;
  m.normal = n / n.norm(2, 1, true);
  m.diffuse = torch::cat({0.5 + 0.3 * x * sign, 0.4 + 0.2 * y, 0.3 + 0 * x}, 1).clamp(0.05, 0.9);
  m.roughness = (0.5 + 0.3 * y * sign).clamp(0.1, 0.9);
  m.specular = torch::full({2, 3, 32, 32}, 0.04) + 0.3 * (x > 0.5).to(at::kFloat);
  return m;
}

TEST(Training, TinyNetworkOverfitsOneBatch) {
  at::set_num_threads(1);  // tiny tensors: a second thread only adds synchronisation
  NetworkConfig c;
  c.width = 0.25;
  c.depth = 5;
  UNet net(c);
  net->initialize(1);
  net->train();
  const Svbrdf target = target_maps();
  const at::Tensor photo = render_flash(target).clamp(0, 1);

  auto gen = make_cpu_generator(9);
  const auto eval_scenes = sample_loss_scenes(2, {}, gen, at::kFloat);  // fixed, for measuring
  auto measure = [&] {
    torch::NoGradGuard no_grad;
    return rendering_loss(net->predict(photo, false), target, eval_scenes).item<double>();
  };
  const double before = measure();
  torch::optim::Adam adam(net->parameters(), torch::optim::AdamOptions(2e-3).betas({0.5, 0.999}));
  double after = before;
  int step = 0;
  while (step < 300 && after > 0.5 * before) {
    ++step;
    adam.zero_grad();
    at::Tensor loss = training_loss(net->predict(photo), target, {}, gen);  // fresh scenes
    loss.backward();
    adam.step();
    if (step % 25 == 0) after = measure();
  }
  RecordProperty("steps", step);
  std::cerr << "overfit: loss " << before << " -> " << after << " in " << step << " steps\n";
  EXPECT_LT(after, 0.5 * before) << "before " << before << ", after " << after;
}

}  // namespace
}  // namespace flashmat
