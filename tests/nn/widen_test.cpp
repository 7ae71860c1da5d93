// Widening a network (widen.h): the wide network computes what the narrow one did, its extra
// channels are not copies that stay equal under training, and mismatched configs are refused.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "flashmat/base/error.h"
#include "flashmat/model/network.h"
#include "flashmat/train/widen.h"

namespace flashmat {
namespace {

NetworkConfig config(double width, int depth = 5) {
  NetworkConfig c;
  c.width = width;
  c.depth = depth;
  return c;
}

// A narrow network whose parameters are all far from their initialisation, so a widening
// that dropped or mis-indexed any of them would show in the output.
UNet perturbed(const NetworkConfig& c, uint64_t seed) {
  UNet net(c);
  net->initialize(seed);
  torch::NoGradGuard no_grad;
  torch::manual_seed(static_cast<int64_t>(seed));
  for (auto& p : net->parameters()) p.add_(torch::randn_like(p) * 0.2);
  net->eval();
  return net;
}

TEST(Widen, WideNetworkComputesTheSameFunction) {
  torch::NoGradGuard no_grad;
  UNet narrow = perturbed(config(0.125), 3);
  narrow->to(torch::kDouble);
  for (double width : {0.125, 0.1875, 0.25, 0.5}) {
    UNet wide(config(width));
    wide->to(torch::kDouble);
    widen_network(*narrow, *wide, 11);
    wide->eval();
    EXPECT_GT(wide->parameter_count(), width > 0.125 ? narrow->parameter_count() : 0);
    // The same function, widened and compared in double: this network amplifies rounding
    // (instance norm over a few pixels) by about 1e4, by amounts that differ between CPUs'
    // float kernels, so float would only show agreement to ~1e-3.
    const auto x = torch::rand({2, 3, 64, 64}, torch::kDouble);
    const auto a = narrow->forward_linear(x), b = wide->forward_linear(x);
    const double difference = (a - b).abs().max().item<double>();
    EXPECT_LE(difference, 1e-8) << "width " << width;
    // And the comparison is sensitive: the last layer's weights moved by 1e-4 show.
    auto weight = wide->named_parameters()["dec5.conv.weight"];  // the last layer
    weight.add_(torch::randn_like(weight) * 1e-4);
    const double moved =
        (narrow->forward_linear(x) - wide->forward_linear(x)).abs().max().item<double>();
    EXPECT_GT(moved, 1e-6) << "width " << width;
    // Not a trivial agreement: the output varies across the image and between the photos.
    EXPECT_GT((a[0] - a[1]).abs().max().item<double>(), 1e-2);
  }
}

// Coordinates added to a network without them (and a larger width at once): the same
// function, since the new input channels start with zero weights; then they get gradients.
TEST(Widen, AddedCoordinatesKeepTheFunction) {
  torch::NoGradGuard no_grad;
  UNet narrow = perturbed(config(0.125), 7);
  narrow->to(torch::kDouble);
  const auto x = torch::rand({2, 3, 64, 64}, torch::kDouble);
  for (double width : {0.125, 0.25}) {
    NetworkConfig c = config(width);
    c.coordinates = true;
    UNet wide(c);
    wide->to(torch::kDouble);
    widen_network(*narrow, *wide, 3);
    wide->eval();
    EXPECT_LE((narrow->forward_linear(x) - wide->forward_linear(x)).abs().max().item<double>(),
              1e-8)
        << "width " << width;
    const auto w = wide->named_parameters()["enc1.conv.weight"];
    EXPECT_EQ(w.size(1), 5);
    EXPECT_EQ(w.narrow(1, 3, 2).abs().max().item<double>(), 0.0);
  }
  NetworkConfig c = config(0.125);
  c.coordinates = true;
  UNet wide(c);
  narrow->to(torch::kFloat);
  widen_network(*narrow, *wide, 3);
  torch::AutoGradMode grad(true);
  wide->forward_linear(torch::rand({2, 3, 64, 64}), false).pow(2).mean().backward();
  const auto g = wide->named_parameters()["enc1.conv.weight"].grad().narrow(1, 3, 2);
  EXPECT_GT(g.abs().max().item<double>(), 0.0);
}

TEST(Widen, IsDeterministicPerSeedAndBreaksSymmetry) {
  UNet narrow = perturbed(config(0.125), 5);
  UNet a(config(0.25)), b(config(0.25)), c(config(0.25));
  widen_network(*narrow, *a, 1);
  widen_network(*narrow, *b, 1);
  widen_network(*narrow, *c, 2);
  const auto pa = a->named_parameters(), pb = b->named_parameters(), pc = c->named_parameters();
  bool any_differs = false;
  for (const auto& item : pa) {
    EXPECT_TRUE(item.value().equal(pb[item.key()])) << item.key();
    any_differs = any_differs || !item.value().equal(pc[item.key()]);
  }
  EXPECT_TRUE(any_differs);

  // Every wide channel of enc2 (32 of them from 16) gets its own gradient: no two rows of its
  // conv weight receive the same one, so copies drift apart when trained.
  a->train();
  auto out = a->forward_linear(torch::rand({2, 3, 64, 64}), false);
  out.pow(2).mean().backward();
  const auto grad = a->named_parameters()["enc2.conv.weight"].grad().flatten(1);
  ASSERT_EQ(grad.size(0), 32);
  for (int64_t i = 0; i < grad.size(0); ++i) {
    for (int64_t j = i + 1; j < grad.size(0); ++j) {
      EXPECT_GT((grad[i] - grad[j]).abs().max().item<double>(), 0.0) << i << " " << j;
    }
  }
}

TEST(Widen, RefusesAnythingButALargerWidthOrAddedCoordinates) {
  UNet narrow(config(0.25));
  EXPECT_TRUE(can_widen(config(0.25), config(0.375)));
  EXPECT_TRUE(can_widen(config(0.25), config(0.25)));
  EXPECT_FALSE(can_widen(config(0.25), config(0.125)));
  EXPECT_FALSE(can_widen(config(0.25), config(0.5, 6)));
  NetworkConfig other_prior = config(0.5);
  other_prior.prior_specular = 0.1;
  EXPECT_FALSE(can_widen(config(0.25), other_prior));
  NetworkConfig with_coordinates = config(0.25);
  with_coordinates.coordinates = true;
  EXPECT_TRUE(can_widen(config(0.25), with_coordinates));
  EXPECT_FALSE(can_widen(with_coordinates, config(0.25)));  // they cannot be taken away
  UNet thinner(config(0.125)), deeper(config(0.5, 6));
  EXPECT_THROW(widen_network(*narrow, *thinner, 1), Error);
  EXPECT_THROW(widen_network(*narrow, *deeper, 1), Error);
}

}  // namespace
}  // namespace flashmat
