// safetensors files: round trips, refusal of damaged or mismatched files, model metadata.
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "flashmat/base/error.h"
#include "flashmat/model/weights.h"

namespace flashmat {
namespace {

namespace fs = std::filesystem;

fs::path temp_path(const std::string& name) {
  auto dir = fs::temp_directory_path() / ("flashmat_weights_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir / name;
}

NetworkConfig tiny() {
  NetworkConfig c;
  c.width = 0.125;
  c.depth = 4;
  return c;
}

// Expects Error(kBadWeights) whose message contains `fragment`.
void expect_bad(const std::string& bytes, const std::string& fragment) {
  try {
    decode_safetensors(bytes, "test.safetensors");
    FAIL() << "accepted; expected an error mentioning '" << fragment << "'";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kBadWeights) << e.what();
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

std::string with_header(const std::string& json, const std::string& data) {
  std::string out(8, '\0');
  const uint64_t n = json.size();
  std::memcpy(out.data(), &n, 8);
  return out + json + data;
}

TEST(Safetensors, RoundTripInEveryStorageDtype) {
  NamedTensors tensors = {{"a.weight", torch::randn({3, 4, 2})},
                          {"b", torch::tensor({1.0f, -2.5f, 1e-3f})},
                          {"empty", torch::zeros({0, 5})}};
  const std::map<std::string, std::string> meta = {{"k", "v"}, {"json", R"({"x":1})"}};
  for (auto dtype : {WeightsDtype::kF32, WeightsDtype::kF16, WeightsDtype::kBF16}) {
    WeightsFile f = decode_safetensors(encode_safetensors(tensors, meta, dtype));
    EXPECT_EQ(f.metadata, meta);
    EXPECT_EQ(f.storage, dtype);
    ASSERT_EQ(f.tensors.size(), 3u);
    const double tol = dtype == WeightsDtype::kF32 ? 0 : dtype == WeightsDtype::kF16 ? 2e-3 : 1e-2;
    for (const auto& [name, t] : tensors) {
      const at::Tensor* back = f.find(name);
      ASSERT_NE(back, nullptr) << name;
      EXPECT_EQ(back->sizes(), t.sizes());
      EXPECT_EQ(back->scalar_type(), at::kFloat);
      if (t.numel()) {
        EXPECT_LE(((*back - t).abs() / (t.abs() + 1e-3)).max().item<double>(), tol) << name;
      }
    }
  }
}

TEST(Safetensors, HeaderIsStandardJsonWithAlignedData) {
  const std::string bytes = encode_safetensors({{"w", torch::ones({2, 2})}}, {{"m", "1"}});
  uint64_t n;
  std::memcpy(&n, bytes.data(), 8);
  EXPECT_EQ((8 + n) % 8, 0u);
  const std::string header = bytes.substr(8, n);
  EXPECT_NE(header.find(R"("w":{"data_offsets":[0,16],"dtype":"F32","shape":[2,2]})"),
            std::string::npos)
      << header;
  EXPECT_NE(header.find(R"("__metadata__":{"m":"1"})"), std::string::npos) << header;
  EXPECT_EQ(bytes.size(), 8 + n + 16);
}

TEST(Safetensors, RefusesTruncatedFiles) {
  const std::string good = encode_safetensors({{"w", torch::ones({16, 16})}}, {});
  expect_bad(good.substr(0, 5), "too short");
  expect_bad(good.substr(0, 20), "header length");
  expect_bad(good.substr(0, good.size() - 1), "outside");
}

TEST(Safetensors, RefusesGarbage) {
  expect_bad("", "too short");
  expect_bad(std::string(64, '\xff'), "header length");
  expect_bad(with_header("[1,2]   ", ""), "not start with '{'");
  expect_bad(with_header("{\"a\":   ", ""), "not valid JSON");
  expect_bad(
      with_header(R"({"w":{"dtype":"I64","shape":[1],"data_offsets":[0,8]}})", std::string(8, 0)),
      "unsupported dtype I64");
  expect_bad(
      with_header(R"({"w":{"dtype":"F32","shape":[3],"data_offsets":[0,8]}})", std::string(8, 0)),
      "needs 12 bytes");
  expect_bad(
      with_header(R"({"w":{"dtype":"F32","shape":[-1],"data_offsets":[0,4]}})", std::string(4, 0)),
      "non-negative");
  expect_bad(with_header(R"({"w":{"dtype":"F32","shape":[1]}})", ""), "needs dtype");
  // Overlapping and holey buffers.
  expect_bad(with_header(R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[0,4]},)"
                         R"("b":{"dtype":"F32","shape":[1],"data_offsets":[0,4]}})",
                         std::string(8, 0)),
             "overlapping");
  expect_bad(
      with_header(R"({"a":{"dtype":"F32","shape":[1],"data_offsets":[0,4]}})", std::string(8, 0)),
      "trailing");
  expect_bad(with_header(R"({"__metadata__":{"k":1}})", ""), "not a string");
  std::mt19937 rng(1);
  for (int i = 0; i < 50; ++i) {  // random bytes never crash the reader
    std::string junk(rng() % 200, '\0');
    for (char& c : junk) c = static_cast<char>(rng());
    EXPECT_THROW(decode_safetensors(junk), Error);
  }
}

TEST(Safetensors, FilesAreWrittenAtomicallyAndMissingFilesAreIoErrors) {
  const fs::path p = temp_path("atomic.safetensors");
  write_safetensors(p.string(), {{"x", torch::ones({2})}}, {});
  EXPECT_FALSE(fs::exists(p.string() + ".tmp"));
  EXPECT_EQ(read_safetensors(p.string()).tensors.size(), 1u);
  try {
    read_safetensors(temp_path("missing.safetensors").string());
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kIoError);
  }
}

TEST(ModelFile, RoundTripKeepsWeightsAndMetadata) {
  UNet net(tiny());
  net->initialize(3);
  ModelInfo info;
  info.training_steps = 1234;
  info.generator_version = "synth-1";
  info.evaluation = R"({"rmse_render":0.1})";
  info.description = "test";
  info.extra["note"] = "kept";
  const fs::path p = temp_path("model.safetensors");
  save_model(p.string(), net, info, WeightsDtype::kF32);
  ModelInfo back;
  UNet loaded = load_model(p.string(), &back);
  EXPECT_EQ(back.config.width, 0.125);
  EXPECT_EQ(back.config.depth, 4);
  EXPECT_EQ(back.training_steps, 1234);
  EXPECT_EQ(back.steps_before, 0);
  EXPECT_EQ(back.generator_version, "synth-1");
  EXPECT_EQ(back.evaluation, info.evaluation);
  EXPECT_EQ(back.extra.at("note"), "kept");
  EXPECT_FALSE(loaded->is_training());
  auto a = net->named_parameters(), b = loaded->named_parameters();
  for (const auto& item : a) EXPECT_TRUE(item.value().equal(b[item.key()])) << item.key();

  const WeightsFile raw = read_safetensors(p.string());
  EXPECT_NE(raw.metadata.at("architecture").find("\"depth\":4"), std::string::npos);
  EXPECT_EQ(raw.metadata.count("training_steps_before"), 0u);  // only for fine-tunes

  info.steps_before = 100;  // a fine-tune of a 100-step model
  save_model(p.string(), net, info, WeightsDtype::kF32);
  load_model(p.string(), &back);
  EXPECT_EQ(back.steps_before, 100);
  EXPECT_EQ(back.total_steps(), 1334);
  EXPECT_EQ(back.extra.count("training_steps_before"), 0u);
  EXPECT_EQ(raw.metadata.at("input_transform"), kInputTransformDescription);

  save_model(p.string(), net, info, WeightsDtype::kF16);  // half the size, close weights
  UNet half = load_model(p.string());
  torch::NoGradGuard no_grad;
  net->eval();
  auto x = torch::rand({1, 3, 64, 64});
  EXPECT_LT((half->forward_linear(x) - net->forward_linear(x)).abs().max().item<double>(), 1e-2);
}

TEST(ModelFile, RefusesMismatchedTensors) {
  UNet net(tiny());
  const WeightsFile good = decode_safetensors(encode_safetensors(module_tensors(*net), {}));
  auto expect_refused = [&](const WeightsFile& f, const std::string& fragment) {
    UNet target(tiny());
    try {
      load_module_tensors(*target, f, "m.safetensors");
      FAIL() << "accepted; expected '" << fragment << "'";
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ErrorCode::kBadWeights);
      EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
    }
  };
  WeightsFile missing = good;
  missing.tensors.erase(missing.tensors.begin());
  expect_refused(missing, "missing tensor '" + good.tensors.front().first + "'");
  WeightsFile extra = good;
  extra.tensors.emplace_back("bogus.weight", torch::zeros({1}));
  expect_refused(extra, "unexpected tensor 'bogus.weight'");
  WeightsFile reshaped = good;
  reshaped.tensors.front().second = torch::zeros({1, 2, 3});
  expect_refused(reshaped, "expected shape");
  // A file of another architecture: names or shapes disagree.
  NetworkConfig wider = tiny();
  wider.width = 0.25;
  UNet other(wider);
  expect_refused(decode_safetensors(encode_safetensors(module_tensors(*other), {})),
                 "expected shape");
}

TEST(ModelFile, RefusesFilesWithoutModelMetadata) {
  const fs::path p = temp_path("plain.safetensors");
  write_safetensors(p.string(), {{"x", torch::ones({2})}}, {{"format", "something-else"}});
  try {
    load_model(p.string());
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kBadWeights);
    EXPECT_NE(std::string(e.what()).find("format"), std::string::npos) << e.what();
  }
  UNet net(tiny());
  auto tensors = module_tensors(*net);
  write_safetensors(p.string(), tensors,
                    {{"format", "flashmat-unet/1"}, {"architecture", R"({"model":"x"})"}});
  EXPECT_THROW(load_model(p.string()), Error);
  // A step count that is not a count.
  for (const char* steps : {"12x", "-3", "many"}) {
    write_safetensors(p.string(), tensors,
                      {{"format", "flashmat-unet/1"},
                       {"architecture", network_config_to_json(net->config())},
                       {"training_steps_before", steps}});
    try {
      load_model(p.string());
      FAIL() << steps;
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ErrorCode::kBadWeights);
      EXPECT_NE(std::string(e.what()).find("training_steps_before"), std::string::npos) << e.what();
    }
  }
}

TEST(WeightsDtype, NamesParse) {
  EXPECT_EQ(parse_weights_dtype("fp16"), WeightsDtype::kF16);
  EXPECT_EQ(parse_weights_dtype("BF16"), WeightsDtype::kBF16);
  EXPECT_EQ(parse_weights_dtype("f32"), WeightsDtype::kF32);
  EXPECT_THROW(parse_weights_dtype("int8"), Error);
}

}  // namespace
}  // namespace flashmat
