// Predictor: loading, fallback, refusals, concurrent use, bf16, photos, uncertainty.
#include <filesystem>
#include <fstream>
#include <thread>

#include <gtest/gtest.h>
#include <torch/torch.h>
#include <opencv2/imgcodecs.hpp>

#include "flashmat/base/error.h"
#include "flashmat/maps/dihedral.h"
#include "flashmat/model/inference.h"
#include "flashmat/model/weights.h"
#include "flashmat/synth/synth.h"

namespace flashmat {
namespace {

namespace fs = std::filesystem;

class PredictorTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    at::set_num_threads(1);  // small tensors; several predicting threads in one test
    dir_ = fs::temp_directory_path() / ("flashmat_inference_test_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
    NetworkConfig c;
    c.width = 0.125;
    c.depth = 6;
    UNet net(c);
    net->initialize(11);
    ModelInfo info;
    info.training_steps = 42;
    save_model(model_path(), net, info, WeightsDtype::kF16);
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  static std::string model_path() { return (dir_ / "tiny.safetensors").string(); }

  static PredictorOptions options(bool bf16 = false) {
    PredictorOptions o;
    o.model_path = model_path();
    o.threads = 1;
    o.bf16 = bf16;
    return o;
  }
  static fs::path dir_;
};
fs::path PredictorTest::dir_;

TEST_F(PredictorTest, LoadsAModelAndPredictsMaps) {
  auto p = Predictor::load(options());
  EXPECT_TRUE(p->trained());
  EXPECT_NE(p->description().find("42 steps"), std::string::npos) << p->description();
  EXPECT_EQ(p->description().find("fine-tuning"), std::string::npos) << p->description();
  // A name, not the server's path (descriptions reach API clients).
  EXPECT_EQ(p->description().find(dir_.string()), std::string::npos) << p->description();
  EXPECT_EQ(p->input_stride(), 64);
  Prediction r = p->predict(torch::rand({1, 3, 128, 128}));
  r.maps.check();
  EXPECT_EQ(r.maps.diffuse.sizes(), (std::vector<int64_t>{1, 3, 128, 128}));
  EXPECT_EQ(r.input.sizes(), (std::vector<int64_t>{1, 3, 128, 128}));
  EXPECT_GT(r.timings.inference_ms, 0.0);
  EXPECT_GE(r.timings.total_ms, r.timings.inference_ms);
  EXPECT_FALSE(r.maps.diffuse.requires_grad());
}

TEST_F(PredictorTest, MissingModelFallsBackOnlyWhenAllowed) {
  PredictorOptions o = options();
  o.model_path = (dir_ / "nope.safetensors").string();
  try {
    Predictor::load(o);
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kIoError);
  }
  o.allow_untrained = true;
  o.untrained_width = 0.125;
  auto p = Predictor::load(o);
  EXPECT_FALSE(p->trained());
  EXPECT_NE(p->description().find("untrained"), std::string::npos);
  EXPECT_EQ(p->predict(torch::rand({1, 3, 256, 256})).maps.width(), 256);
  // Seeded: two fallbacks agree.
  auto q = Predictor::load(o);
  auto x = torch::rand({1, 3, 256, 256});
  EXPECT_TRUE(p->predict(x).maps.diffuse.equal(q->predict(x).maps.diffuse));
}

TEST_F(PredictorTest, CorruptModelIsRefusedEvenWithFallback) {
  const std::string path = (dir_ / "corrupt.safetensors").string();
  {
    std::ifstream in(model_path(), std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), {});
    std::ofstream(path, std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  }
  PredictorOptions o = options();
  o.model_path = path;
  o.allow_untrained = true;
  try {
    Predictor::load(o);
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kBadWeights) << e.what();
  }
}

TEST_F(PredictorTest, RefusesBadInputsAndOptions) {
  auto p = Predictor::load(options());
  for (auto shape : {std::vector<int64_t>{1, 3, 100, 128}, std::vector<int64_t>{1, 1, 64, 64},
                     std::vector<int64_t>{3, 64, 64}}) {
    try {
      p->predict(torch::rand(shape));
      FAIL() << c10::str(shape);
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ErrorCode::kInvalidArgument);
    }
  }
  PredictorOptions o = options();
  o.device = "tpu";
  EXPECT_THROW(Predictor::load(o), Error);
  if (!torch::cuda::is_available()) {
    o.device = "cuda";
    try {
      Predictor::load(o);
      FAIL();
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ErrorCode::kUnsupported);
    }
  }
  EXPECT_THROW(image_to_tensor(cv::Mat(4, 4, CV_8UC3)), Error);
}

// Unit normals within a few degrees of +z, from torch's global generator.
at::Tensor gently_tilted_normals(int64_t batch, int64_t height, int64_t width) {
  return unit_length(torch::randn({batch, 3, height, width}) * 0.1 +
                     torch::tensor({0.0f, 0.0f, 1.0f}).view({1, 3, 1, 1}));
}

TEST(MendEdgeTexels, ReplacesTheOuterRingAndLevelsTheFramesOfTheAlbedoMaps) {
  at::manual_seed(4);
  const int64_t s = 48, k = kEdgeLevelRings;
  // A textured map with smooth level changes, then a frame darkened to 0.4 of it in the outer
  // k rings, the outermost ring garbage (as zero padding leaves it).
  const at::Tensor texture =
      0.2 + 0.1 * torch::rand({1, 3, s, s}) + 0.1 * torch::linspace(0, 1, s).view({1, 1, 1, s});
  at::Tensor framed = texture.clone();
  at::Tensor mask = torch::zeros({1, 1, s, s});
  mask.slice(2, 0, k).fill_(1);
  mask.slice(2, s - k, s).fill_(1);
  mask.slice(3, 0, k).fill_(1);
  mask.slice(3, s - k, s).fill_(1);
  framed = framed * (1 - 0.6 * mask);
  framed.select(2, 0).fill_(0.9);
  Svbrdf raw = constant_svbrdf(1, s, s, 0.3, 0.5, 0.04);
  raw.diffuse = framed;
  raw.normal = gently_tilted_normals(1, s, s);
  const Svbrdf mended = mend_edge_texels(raw);
  auto inner = [&](const at::Tensor& m, int64_t r) {
    return m.slice(2, r, s - r).slice(3, r, s - r);
  };
  // Inside the frame nothing changes; the normals change only in the outer ring, copied from
  // the ring inside it.
  EXPECT_TRUE(inner(mended.diffuse, k).equal(inner(raw.diffuse, k)));
  EXPECT_TRUE(inner(mended.normal, 1).equal(inner(raw.normal, 1)));
  EXPECT_TRUE(mended.normal.select(2, 0)
                  .slice(2, 1, s - 1)
                  .equal(raw.normal.select(2, 1).slice(2, 1, s - 1)));
  // The frame's level is the texture's again (local means within 10 %, from 0.4x), ...
  auto ring_mean = [&](const at::Tensor& m, int64_t r) {
    return (inner(m, r).sum() - inner(m, r + 1).sum()).item<double>() /
           double((s - 2 * r) * (s - 2 * r) - (s - 2 * r - 2) * (s - 2 * r - 2));
  };
  for (int64_t r = 0; r < k; ++r) {
    SCOPED_TRACE(r);
    EXPECT_NEAR(ring_mean(mended.diffuse, r) / ring_mean(texture, r), 1.0, 0.1);
  }
  // ... and the texture along an edge survives (ring 2 of the top edge, away from corners).
  auto line = [&](const at::Tensor& m) { return m.select(2, 2).slice(2, k, s - k).flatten(); };
  const at::Tensor a = line(mended.diffuse) - line(mended.diffuse).mean();
  const at::Tensor b = line(texture) - line(texture).mean();
  EXPECT_GT((a * b).sum().item<double>() / (a.norm() * b.norm()).item<double>(), 0.9);
  // A map without a frame keeps its level.
  const Svbrdf plain = mend_edge_texels(constant_svbrdf(1, s, s, 0.3, 0.5, 0.04));
  EXPECT_TRUE(plain.diffuse.allclose(torch::full({1, 3, s, s}, 0.3), 1e-5, 1e-6));
  // Maps too small for a frame inside a frame get only the outer ring.
  const Svbrdf small = mend_edge_texels(constant_svbrdf(1, 5, 5, 0.5, 0.4, 0.04));
  EXPECT_TRUE(small.diffuse.allclose(torch::full({1, 3, 5, 5}, 0.5)));
  const Svbrdf tiny = mend_edge_texels(constant_svbrdf(1, 2, 2, 0.5, 0.4, 0.04));
  EXPECT_EQ(tiny.height(), 2);  // too small to have a ring inside: as it was
}

TEST(MendEdgeTexels, LevelsEachEdgeAndRingOnItsOwnAndTurnsWithTheMaps) {
  at::manual_seed(5);
  const int64_t b = 2, h = 40, w = 56, k = kEdgeLevelRings;
  const at::Tensor texture = 0.3 + 0.2 * torch::rand({b, 3, h, w});
  const at::Tensor rough_texture = 0.4 + 0.2 * torch::rand({b, 1, h, w});
  // Each edge and ring darkened (or brightened) by its own factor, the corners by both edges'.
  const double factor[4][kEdgeLevelRings] = {
      {0.3, 0.5, 0.7, 0.9}, {1.5, 1.3, 1.2, 1.1}, {0.6, 0.6, 0.8, 0.8}, {0.4, 0.9, 0.5, 0.9}};
  at::Tensor scale = torch::ones({b, 1, h, w});
  for (int64_t r = 0; r < k; ++r) {
    scale.select(2, r).mul_(factor[0][r]);          // top
    scale.select(2, h - 1 - r).mul_(factor[1][r]);  // bottom
    scale.select(3, r).mul_(factor[2][r]);          // left
    scale.select(3, w - 1 - r).mul_(factor[3][r]);  // right
  }
  Svbrdf raw = constant_svbrdf(b, h, w, 0.3, 0.5, 0.04);
  raw.diffuse = texture * scale;
  raw.roughness = rough_texture * scale;
  raw.normal = gently_tilted_normals(b, h, w);
  const Svbrdf mended = mend_edge_texels(raw);
  // A ring of one edge, between the side frames, against the same texels of the texture.
  auto strip = [&](const at::Tensor& m, int edge, int64_t r) {
    switch (edge) {
      case 0:
        return m.select(2, r).narrow(2, k, w - 2 * k);
      case 1:
        return m.select(2, h - 1 - r).narrow(2, k, w - 2 * k);
      case 2:
        return m.select(3, r).narrow(2, k, h - 2 * k);
      default:
        return m.select(3, w - 1 - r).narrow(2, k, h - 2 * k);
    }
  };
  for (int edge = 0; edge < 4; ++edge) {
    for (int64_t r = 1; r < k; ++r) {  // ring 0 is ring 1's copy
      SCOPED_TRACE(std::to_string(edge) + " ring " + std::to_string(r));
      for (int64_t i = 0; i < b; ++i) {
        const double d = strip(mended.diffuse[i].unsqueeze(0), edge, r).mean().item<double>() /
                         strip(texture[i].unsqueeze(0), edge, r).mean().item<double>();
        const double g = strip(mended.roughness[i].unsqueeze(0), edge, r).mean().item<double>() /
                         strip(rough_texture[i].unsqueeze(0), edge, r).mean().item<double>();
        EXPECT_NEAR(d, 1.0, 0.06);
        EXPECT_NEAR(g, 1.0, 0.06);
      }
    }
  }
  // The outer ring of every edge is the ring inside it, before levelling: for normals as is.
  EXPECT_TRUE(strip(mended.normal, 1, 0).equal(strip(raw.normal, 1, 1)));
  EXPECT_TRUE(strip(mended.normal, 3, 0).equal(strip(raw.normal, 3, 1)));
  EXPECT_TRUE(strip(mended.normal, 2, 0).equal(strip(raw.normal, 2, 1)));
  EXPECT_LE(mended.diffuse.max().item<double>(), 1.0);
  EXPECT_TRUE(at::isfinite(mended.diffuse).all().item<bool>());
  // Turning or mirroring the maps turns the result (predict_symmetrised relies on it).
  Svbrdf square = constant_svbrdf(1, 48, 48, 0.3, 0.5, 0.04);
  square.diffuse = 0.2 + 0.3 * torch::rand({1, 3, 48, 48});
  square.diffuse.narrow(2, 0, 3).mul_(0.4);
  square.diffuse.narrow(3, 45, 3).mul_(0.6);
  square.roughness = torch::rand({1, 1, 48, 48});
  square.normal = gently_tilted_normals(1, 48, 48);
  const Svbrdf levelled = mend_edge_texels(square);
  for (int code = 1; code < 8; ++code) {
    SCOPED_TRACE(code);
    const Svbrdf a = mend_edge_texels(apply_dihedral(square, {code}));
    const Svbrdf e = apply_dihedral(levelled, {code});
    EXPECT_TRUE(a.diffuse.allclose(e.diffuse, 1e-5, 1e-6));
    EXPECT_TRUE(a.roughness.allclose(e.roughness, 1e-5, 1e-6));
    EXPECT_TRUE(a.normal.allclose(e.normal, 1e-5, 1e-6));
  }
  // A black map stays black (the gains are bounded, not 0 / 0).
  const Svbrdf black = mend_edge_texels(constant_svbrdf(1, 16, 16, 0.0, 0.0, 0.0));
  EXPECT_TRUE(at::isfinite(black.diffuse).all().item<bool>());
  EXPECT_EQ(black.diffuse.abs().max().item<double>(), 0.0);
}

TEST_F(PredictorTest, SymmetrisedPredictionIsEquivariantAndValid) {
  UNet net = load_model(model_path());
  at::manual_seed(3);
  const at::Tensor photo = torch::rand({2, 3, 64, 64});
  // One pass is the plain network, its edge rings mended (mend_edge_texels, tested above).
  const Svbrdf raw = decode_network(net->forward_linear(photo, false).detach());
  const Svbrdf plain = mend_edge_texels(raw);
  const Svbrdf one = predict_symmetrised(net, photo, 1, false);
  EXPECT_TRUE(one.diffuse.allclose(plain.diffuse, 1e-5, 1e-6));
  EXPECT_TRUE(one.normal.allclose(plain.normal, 1e-5, 1e-6));
  EXPECT_FALSE(plain.diffuse.select(2, 0).equal(raw.diffuse.select(2, 0)));
  // Averaged over all eight transforms, turning the photo turns the maps, normals included.
  const Svbrdf all = predict_symmetrised(net, photo, 8, false);
  all.check();
  EXPECT_TRUE(at::allclose(all.normal.norm(2, 1), at::ones({2, 64, 64}), 1e-4, 1e-5));
  for (int code : {1, 5, 6}) {
    SCOPED_TRACE(code);
    const Svbrdf turned = predict_symmetrised(net, apply_dihedral_image(photo, code), 8, false);
    const Svbrdf expected = apply_dihedral(all, {code, code});
    EXPECT_TRUE(turned.normal.allclose(expected.normal, 1e-3, 1e-4));
    EXPECT_TRUE(turned.roughness.allclose(expected.roughness, 1e-3, 1e-4));
    EXPECT_TRUE(turned.diffuse.allclose(expected.diffuse, 1e-3, 1e-4));
  }
  // The plain network is not equivariant (else the average would be pointless).
  const Svbrdf plain_turned =
      decode_network(net->forward_linear(apply_dihedral_image(photo, 5), false).detach());
  EXPECT_FALSE(plain_turned.diffuse.allclose(apply_dihedral(plain, {5, 5}).diffuse, 1e-3, 1e-4));
  EXPECT_EQ(symmetry_codes(4), (std::vector<int>{0, 3, 5, 6}));
  EXPECT_THROW(predict_symmetrised(net, photo, 3, false), Error);
  // Through the Predictor: by default two passes, the photo and its half turn.
  PredictorOptions o = options();
  EXPECT_EQ(o.symmetries, 2);
  EXPECT_EQ(symmetry_codes(2), (std::vector<int>{0, 3}));
  const Prediction by_default = Predictor::load(o)->predict(photo.narrow(0, 0, 1));
  EXPECT_TRUE(by_default.maps.diffuse.allclose(
      predict_symmetrised(net, photo.narrow(0, 0, 1), 2, false).diffuse, 1e-4, 1e-5));
  EXPECT_FALSE(by_default.maps.diffuse.allclose(plain.diffuse.narrow(0, 0, 1), 1e-3, 1e-4));
  // A count per call overrides the loaded one; 0 keeps it; a bad count is refused.
  const auto two = Predictor::load(o);
  const Svbrdf four = predict_symmetrised(net, photo.narrow(0, 0, 1), 4, false);
  EXPECT_TRUE(
      two->predict(photo.narrow(0, 0, 1), 4).maps.roughness.allclose(four.roughness, 1e-4, 1e-5));
  EXPECT_TRUE(two->predict(photo.narrow(0, 0, 1), 0).maps.diffuse.equal(by_default.maps.diffuse));
  EXPECT_THROW(two->predict(photo.narrow(0, 0, 1), 3), Error);
  o.symmetries = 4;
  Prediction r = Predictor::load(o)->predict(photo.narrow(0, 0, 1));
  r.maps.check();
  EXPECT_TRUE(r.maps.roughness.allclose(four.roughness, 1e-4, 1e-5));
  o.symmetries = 0;
  EXPECT_THROW(Predictor::load(o), Error);
}

TEST_F(PredictorTest, ConcurrentPredictionsMatchSequentialOnes) {
  auto p = Predictor::load(options());
  constexpr int kThreads = 4, kRepeats = 2;
  std::vector<at::Tensor> inputs, expected;
  for (int i = 0; i < kThreads; ++i) {
    inputs.push_back(torch::rand({1, 3, 128, 128}));
    expected.push_back(to_unit_interval(p->predict(inputs.back()).maps));
  }
  std::vector<at::Tensor> got(kThreads * kRepeats);
  std::vector<std::thread> threads;
  for (int i = 0; i < kThreads; ++i) {
    threads.emplace_back([&, i] {
      for (int r = 0; r < kRepeats; ++r) {
        got[i * kRepeats + r] = to_unit_interval(p->predict(inputs[i]).maps);
      }
    });
  }
  for (auto& t : threads) t.join();
  for (int i = 0; i < kThreads * kRepeats; ++i) {
    ASSERT_TRUE(got[i].defined());
    EXPECT_TRUE(got[i].allclose(expected[i / kRepeats], 1e-5, 1e-6)) << i;
  }
}

TEST_F(PredictorTest, Bf16StaysCloseToFp32) {
  auto fp32 = Predictor::load(options(false));
  auto bf16 = Predictor::load(options(true));
  auto x = torch::rand({1, 3, 128, 128});
  auto a = to_unit_interval(fp32->predict(x).maps), b = to_unit_interval(bf16->predict(x).maps);
  if (!cpu_has_native_bf16()) {
    // Emulated bf16 is many times slower than float32: the predictor runs float32 instead.
    EXPECT_TRUE(a.equal(b));
    return;
  }
  EXPECT_LT((a - b).abs().max().item<double>(), 0.02);
  EXPECT_LT((a - b).abs().mean().item<double>(), 0.003);
}

// `refine` runs the refinement on the network's maps against the photo the network saw, at
// the network's resolution, and reports it; 0 leaves the prediction as it was.
TEST_F(PredictorTest, RefinesOnlyWhenAskedAndReportsIt) {
  auto p = Predictor::load(options());
  at::manual_seed(5);
  const auto x = torch::rand({1, 3, 256, 256});
  const Prediction plain = p->predict(x, 1);
  EXPECT_FALSE(plain.refinement);
  EXPECT_EQ(plain.timings.refine_ms, 0);
  const Prediction refined = p->predict(x, 1, 28);
  ASSERT_TRUE(refined.refinement);
  EXPECT_GE(refined.timings.refine_ms, 0);
  EXPECT_LE(refined.refinement->renders, 28);
  if (!refined.refinement->dielectric) {
    EXPECT_TRUE(refined.maps.diffuse.equal(plain.maps.diffuse));
  }
  EXPECT_TRUE(refined.maps.normal.equal(plain.maps.normal));  // the refinement keeps normals
  // A high-resolution photo is refined at the network's side, then upsampled.
  const auto big = at::upsample_bilinear2d(x, {512, 512}, false);
  const Prediction large = p->predict(big, 1, 3);
  ASSERT_TRUE(large.refinement);
  EXPECT_EQ(large.maps.width(), 512);
  EXPECT_THROW(p->predict(x, 1, 2), Error);
  EXPECT_THROW(p->predict(x, 1, -1), Error);
  EXPECT_THROW(p->predict(torch::rand({2, 3, 256, 256}), 1, 3), Error);
}

TEST_F(PredictorTest, PredictsFromPhotoBytes) {
  auto p = Predictor::load(options());
  cv::Mat bgr(300, 400, CV_8UC3, cv::Scalar(60, 120, 200));
  std::vector<uint8_t> png;
  cv::imencode(".png", bgr, png);
  PhotoOptions po;
  po.output_size = 128;
  Prediction r = p->predict_photo(png, po);
  EXPECT_EQ(r.maps.width(), 128);
  EXPECT_EQ(r.photo.format, "png");
  EXPECT_GT(r.timings.prepare_ms, 0.0);
  // RGB order: the red channel (200 in BGR's last slot) is the brightest.
  EXPECT_GT(r.input[0][0].mean().item<double>(), r.input[0][2].mean().item<double>());
  po.output_size = 100;  // not a multiple of the stride
  EXPECT_THROW(p->predict_photo(png, po), Error);
}

TEST_F(PredictorTest, UncertaintyFromMonteCarloDropout) {
  auto p = Predictor::load(options());
  at::Tensor sigma;
  Prediction r = p->predict_with_uncertainty(torch::rand({1, 3, 64, 64}), 4, &sigma);
  r.maps.check();
  ASSERT_TRUE(sigma.defined());
  EXPECT_EQ(sigma.sizes(), (std::vector<int64_t>{1, 1, 64, 64}));
  EXPECT_GT(sigma.mean().item<double>(), 0.0);
  EXPECT_THROW(p->predict_with_uncertainty(torch::rand({1, 3, 64, 64}), 1, &sigma), Error);
}

}  // namespace
}  // namespace flashmat
