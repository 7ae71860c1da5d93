// Fine-tuning the network on its photo (photo_finetune.h): zero steps is the network itself,
// steps bring its render closer to the photo, and the caller's weights come back unchanged.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "flashmat/model/inference.h"
#include "flashmat/render/render.h"
#include "flashmat/train/photo_finetune.h"

namespace flashmat {
namespace {

constexpr int64_t kSide = 64;

UNet small_network() {
  NetworkConfig config;
  config.width = 0.125;
  config.depth = 4;
  UNet net(config);
  net->initialize(3);
  net->eval();
  return net;
}

at::Tensor photo() {
  at::manual_seed(5);
  Svbrdf m = constant_svbrdf(1, kSide, kSide, 0.4, 0.35, 0.04);
  m.diffuse = (m.diffuse * (at::avg_pool2d(at::rand({1, 1, kSide, kSide}), 5, 1, 2) + 0.5))
                  .clamp(0, 1);
  return render_flash(m).clamp(0, 1);
}

std::vector<at::Tensor> weights(const UNet& net) {
  std::vector<at::Tensor> out;
  for (const auto& p : net->parameters()) out.push_back(p.detach().clone());
  return out;
}

TEST(PhotoFinetune, ZeroStepsIsTheNetwork) {
  UNet net = small_network();
  const at::Tensor p = photo();
  FinetuneOptions o;
  o.steps = 0;
  const Svbrdf tuned = finetune_on_photos(net, p, o);
  at::NoGradGuard no_grad;
  const Svbrdf plain = predict_symmetrised(net, p, 1, false);
  EXPECT_TRUE(at::allclose(to_unit_interval(tuned), to_unit_interval(plain)));
}

TEST(PhotoFinetune, FitsThePhotoAndRestoresTheWeights) {
  UNet net = small_network();
  const std::vector<at::Tensor> before = weights(net);
  FinetuneOptions o;
  o.steps = 12;
  o.learning_rate = 1e-3;
  o.prior_weight = 0;
  std::vector<FinetuneReport> reports;
  const at::Tensor p = at::cat({photo(), photo().flip({3})});
  const Svbrdf tuned = finetune_on_photos(net, p, o, &reports);
  ASSERT_EQ(reports.size(), 2u);
  EXPECT_EQ(tuned.diffuse.size(0), 2);
  for (const auto& r : reports) EXPECT_LT(r.photo_error_after, 0.8 * r.photo_error_before);
  const std::vector<at::Tensor> after = weights(net);
  ASSERT_EQ(before.size(), after.size());
  for (size_t i = 0; i < before.size(); ++i) EXPECT_TRUE(at::equal(before[i], after[i])) << i;
}

}  // namespace
}  // namespace flashmat
