// The U-Net: architecture arithmetic, shapes, the global track, gradients, seeding.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include "flashmat/base/error.h"
#include "flashmat/model/network.h"

namespace flashmat {
namespace {

// Parameter count from the paper's layer list, independent of the implementation.
int64_t reference_parameter_count(double width) {
  const int64_t b = std::llround(64 * width);
  const std::vector<int64_t> enc = {b, 2 * b, 4 * b, 8 * b, 8 * b, 8 * b, 8 * b, 8 * b};
  const std::vector<int64_t> dec = {8 * b, 8 * b, 8 * b, 8 * b, 4 * b, 2 * b, b, 9};
  std::vector<int64_t> c = enc;
  c.insert(c.end(), dec.begin(), dec.end());
  int64_t n = 0;
  for (int k = 0; k < 8; ++k) n += (k == 0 ? 3 : enc[k - 1]) * enc[k] * 16;  // stride-2 convs
  for (int j = 0; j < 8; ++j) {
    const int64_t in = j == 0 ? enc[7] : dec[j - 1] + enc[7 - j];  // skip concatenation
    n += in * dec[j] * 16 + dec[j] * dec[j] * 16;                  // two 4x4 convs
  }
  for (int k = 1; k < 16; ++k) {
    if (k != 7 && k != 15) n += 2 * c[k];             // instance norm scale and offset
    n += c[k] * c[k];                                 // injection FC, no bias
    if (k < 15) n += 2 * c[k] * c[k + 1] + c[k + 1];  // global FC with bias
  }
  n += 3 * c[1] + c[1];  // global FC from the input mean
  n += 9;                // output prior
  return n;
}

NetworkConfig small(int depth = 6) {
  NetworkConfig c;
  c.width = 0.125;
  c.depth = depth;
  return c;
}

TEST(UNet, ParameterCountAndChannelsMatchThePaper) {
  EXPECT_EQ(reference_parameter_count(1.0), 79'981'363);  // ~80 M, as the paper says
  UNet net(NetworkConfig{});
  EXPECT_EQ(net->parameter_count(), reference_parameter_count(1.0));
  UNet narrow(small(8));
  EXPECT_EQ(narrow->parameter_count(), reference_parameter_count(0.125));
  const std::vector<int64_t> expected = {64,  128, 256, 512, 512, 512, 512, 512,
                                         512, 512, 512, 512, 256, 128, 64,  9};
  EXPECT_EQ(net->layer_channels(), expected);
}

TEST(UNet, OutputShapesAtAllowedSizes) {
  torch::NoGradGuard no_grad;
  UNet deep(small(8));
  deep->eval();
  auto y = deep->forward_linear(torch::rand({1, 3, 256, 256}));
  EXPECT_EQ(y.sizes(), (std::vector<int64_t>{1, 9, 256, 256}));
  EXPECT_LE(y.abs().max().item<float>(), 1.0f);

  UNet net(small(6));
  net->eval();
  for (auto [h, w] : {std::pair{64, 64}, std::pair{128, 64}, std::pair{64, 192}}) {
    auto out = net->forward_linear(torch::rand({2, 3, h, w}));
    EXPECT_EQ(out.sizes(), (std::vector<int64_t>{2, 9, h, w}));
  }
}

TEST(UNet, RefusesSizesThatAreNotMultiplesOfTheStride) {
  UNet net(small(6));
  for (auto shape : {std::vector<int64_t>{1, 3, 96, 64}, std::vector<int64_t>{1, 3, 32, 32},
                     std::vector<int64_t>{1, 4, 64, 64}, std::vector<int64_t>{3, 64, 64}}) {
    try {
      net->forward(torch::zeros(shape));
      FAIL() << "accepted " << c10::str(shape);
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ErrorCode::kInvalidArgument);
    }
  }
}

TEST(UNet, UntrainedOutputDecodesToThePrior) {
  torch::NoGradGuard no_grad;
  UNet net(small(6));
  net->eval();
  Svbrdf maps = net->predict(torch::rand({1, 3, 64, 64}));
  // The random convolutions perturb the prior only slightly.
  EXPECT_NEAR(maps.diffuse.mean().item<double>(), 0.3, 0.05);
  EXPECT_NEAR(maps.roughness.mean().item<double>(), 0.5, 0.05);
  EXPECT_NEAR(maps.specular.mean().item<double>(), 0.04, 0.03);
  EXPECT_GT(maps.normal.select(1, 2).mean().item<double>(), 0.95);
}

TEST(UNet, GlobalTrackCarriesACornerChangeToTheOppositeCorner) {
  // Depth 2: the convolutions see ~20 pixels, far less than the 128-pixel image, so only the
  // global track (and the instance norm statistics) can connect opposite corners.
  torch::NoGradGuard no_grad;
  UNet net(small(2));
  net->eval();
  auto x = torch::full({1, 3, 128, 128}, 0.2);
  auto y = x.clone();
  y.narrow(2, 0, 16).narrow(3, 0, 16).fill_(1.0);
  auto a = net->forward_linear(x), b = net->forward_linear(y);
  auto far = (a - b).narrow(2, 112, 16).narrow(3, 112, 16).abs().max().item<double>();
  EXPECT_GT(far, 1e-5);
}

TEST(UNet, GradientsReachEveryParameter) {
  UNet net(small(6));
  net->train();
  auto x = torch::rand({2, 3, 64, 64});
  auto target = torch::rand({2, 9, 64, 64}) * 2 - 1;
  (net->forward_linear(x) - target).square().mean().backward();
  for (const auto& p : net->named_parameters()) {
    ASSERT_TRUE(p.value().grad().defined()) << p.key();
    EXPECT_GT(p.value().grad().abs().sum().item<double>(), 0.0) << p.key();
  }
}

TEST(UNet, SameSeedSameWeights) {
  UNet a(small(6)), b(small(6));
  a->initialize(7);
  b->initialize(7);
  auto pa = a->parameters(), pb = b->parameters();
  ASSERT_EQ(pa.size(), pb.size());
  bool any_differs_from_seed_8 = false;
  UNet c(small(6));
  c->initialize(8);
  auto pc = c->parameters();
  for (size_t i = 0; i < pa.size(); ++i) {
    EXPECT_TRUE(pa[i].equal(pb[i]));
    if (!pa[i].equal(pc[i])) any_differs_from_seed_8 = true;
  }
  EXPECT_TRUE(any_differs_from_seed_8);
}

TEST(UNet, DropoutOnlyInTrainingOrWhenAsked) {
  torch::NoGradGuard no_grad;
  UNet net(small(6));
  auto x = torch::rand({1, 3, 64, 64});
  net->eval();
  EXPECT_TRUE(net->forward_linear(x).equal(net->forward_linear(x)));
  EXPECT_FALSE(net->forward_linear(x, true).equal(net->forward_linear(x, true)));
  net->train();
  EXPECT_TRUE(net->forward_linear(x, false).equal(net->forward_linear(x, false)));
}

TEST(NetworkInput, LogTransformMapsZeroAndOneToTheEnds) {
  auto t = network_input_transform(torch::tensor({0.0f, 1.0f, -0.5f, 2.0f, 0.1f}));
  EXPECT_NEAR(t[0].item<double>(), -1.0, 1e-6);
  EXPECT_NEAR(t[1].item<double>(), 1.0, 1e-6);
  EXPECT_NEAR(t[2].item<double>(), -1.0, 1e-6);  // clamped
  EXPECT_NEAR(t[3].item<double>(), 1.0, 1e-6);
  const double expect =
      (std::log(0.11) - std::log(0.01)) / (std::log(1.01) - std::log(0.01)) * 2 - 1;
  EXPECT_NEAR(t[4].item<double>(), expect, 1e-6);
}

TEST(NetworkConfig, JsonRoundTripAndRefusals) {
  NetworkConfig c = small(5);
  c.prior_specular = 0.05;
  NetworkConfig back = network_config_from_json(network_config_to_json(c));
  EXPECT_EQ(back.width, c.width);
  EXPECT_EQ(back.depth, 5);
  EXPECT_EQ(back.prior_specular, 0.05);
  for (const char* bad : {"{", "[]", R"({"model":"other","width":1,"depth":8})",
                          R"({"model":"flashmat-unet","width":1,"depth":12})",
                          R"({"model":"flashmat-unet","width":"x","depth":8})"}) {
    try {
      network_config_from_json(bad);
      FAIL() << bad;
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ErrorCode::kBadWeights) << bad;
    }
  }
  NetworkConfig wrong;
  wrong.depth = 1;
  EXPECT_THROW(UNet{wrong}, Error);
}

TEST(NetworkConfig, CoordinatesRoundTripAndAreAbsentFromOlderConfigs) {
  NetworkConfig c = small(5);
  // Weights and checkpoints written before the field existed keep their exact JSON.
  EXPECT_EQ(network_config_to_json(c).find("coordinates"), std::string::npos);
  EXPECT_FALSE(network_config_from_json(network_config_to_json(c)).coordinates);
  c.coordinates = true;
  EXPECT_TRUE(network_config_from_json(network_config_to_json(c)).coordinates);
  EXPECT_NE(describe_network(c).find("coordinates"), std::string::npos);
}

// The coordinate channels are two more inputs of the first layer only: with their weights at
// zero the network computes what the same network without them does, with weights it does not.
TEST(UNet, CoordinatesAreTwoMoreInputsOfTheFirstLayer) {
  torch::NoGradGuard no_grad;
  NetworkConfig plain = small(4), with = small(4);
  with.coordinates = true;
  UNet a(plain), b(with);
  a->initialize(2);
  b->initialize(2);
  a->eval();
  b->eval();
  auto pa = a->named_parameters(), pb = b->named_parameters();
  ASSERT_EQ(pa.size(), pb.size());
  EXPECT_EQ(b->parameter_count() - a->parameter_count(), 2 * 16 * pb["enc1.conv.weight"].size(0));
  for (const auto& item : pa) {
    at::Tensor& target = pb[item.key()];
    if (item.key() == "enc1.conv.weight") {
      ASSERT_EQ(target.size(1), 5);
      target.narrow(1, 0, 3).copy_(item.value());
      target.narrow(1, 3, 2).zero_();
    } else {
      target.copy_(item.value());
    }
  }
  torch::manual_seed(4);
  const auto photo = torch::rand({2, 3, 64, 64});
  EXPECT_TRUE(a->forward_linear(photo).equal(b->forward_linear(photo)));
  pb["enc1.conv.weight"].narrow(1, 3, 2).normal_(0.0, 0.1);
  EXPECT_GT((a->forward_linear(photo) - b->forward_linear(photo)).abs().max().item<double>(), 1e-3);
}

}  // namespace
}  // namespace flashmat
