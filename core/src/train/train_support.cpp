// Training support: batch sources, checkpoints, the validation set and the loss plot.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "flashmat/base/error.h"
#include "flashmat/maps/map_io.h"
#include "flashmat/train/eval.h"
#include "flashmat/train/train.h"
#include "train_internal.h"

namespace flashmat {
namespace {

class ProceduralSource final : public BatchSource {
 public:
  ProceduralSource(SynthConfig config) : synth_(std::move(config)) {}
  SynthesisBatch next(int64_t batch, at::Generator& gen) const override {
    return synth_.next(batch, gen);
  }
  std::string describe() const override {
    return "procedural data (" + std::to_string(synth_.class_ids().size()) + " classes, " +
           std::to_string(synth_.config().size) + " px)";
  }

 private:
  Synthesizer synth_;
};

int64_t random_below(int64_t n, at::Generator& gen) {
  return n <= 1 ? 0 : at::randint(n, {1}, gen, at::TensorOptions(at::kLong)).item<int64_t>();
}

class DatasetSource final : public BatchSource {
 public:
  DatasetSource(const std::string& dir, int64_t resolution)
      : folder_(dir), dir_(dir), resolution_(resolution) {
    if (folder_.size() == 0)
      throw Error(ErrorCode::kIoError, "dataset folder " + dir + " has no PNG files");
    const DatasetSample first = folder_.load(0);
    if (first.input.size(2) < resolution_) {
      throw Error(ErrorCode::kInvalidArgument,
                  "dataset tiles are " + std::to_string(first.input.size(2)) +
                      " px, smaller than the training resolution " + std::to_string(resolution_));
    }
  }
  SynthesisBatch next(int64_t batch, at::Generator& gen) const override {
    std::vector<at::Tensor> photos;
    std::vector<Svbrdf> maps;
    for (int64_t i = 0; i < batch; ++i) {
      const DatasetSample s = folder_.load(size_t(random_below(int64_t(folder_.size()), gen)));
      const int64_t size = s.input.size(2);
      if (size < resolution_) {
        throw Error(ErrorCode::kInvalidArgument, "dataset tile smaller than the resolution");
      }
      const int64_t y = random_below(size - resolution_ + 1, gen);
      const int64_t x = random_below(size - resolution_ + 1, gen);
      auto crop = [&](const at::Tensor& t) {
        return t.narrow(2, y, resolution_).narrow(3, x, resolution_);
      };
      photos.push_back(crop(s.input));
      maps.push_back({crop(s.maps.normal), crop(s.maps.diffuse), crop(s.maps.roughness),
                      crop(s.maps.specular)});
    }
    return {at::cat(photos, 0).contiguous(), cat(maps), at::full({batch}, -1, at::kLong)};
  }
  std::string describe() const override {
    return "dataset " + dir_ + " (" + std::to_string(folder_.size()) + " samples)";
  }

 private:
  DatasetFolder folder_;
  std::string dir_;
  int64_t resolution_;
};

}  // namespace

std::unique_ptr<BatchSource> make_procedural_source(SynthConfig config, int64_t resolution) {
  config.size = resolution;
  return std::make_unique<ProceduralSource>(std::move(config));
}

std::unique_ptr<BatchSource> make_dataset_source(const std::string& dir, int64_t resolution) {
  return std::make_unique<DatasetSource>(dir, resolution);
}

// ---- Checkpoints ------------------------------------------------------------------------

void write_checkpoint(const std::string& path, const Checkpoint& cp, torch::nn::Module& model,
                      torch::optim::Optimizer& optimizer) {
  torch::serialize::OutputArchive archive, model_archive, optimizer_archive;
  model.save(model_archive);
  optimizer.save(optimizer_archive);
  archive.write("format", c10::IValue(std::string("flashmat-checkpoint/1")));
  archive.write("model", model_archive);
  archive.write("optimizer", optimizer_archive);
  archive.write("step", at::tensor(cp.step, at::kLong));
  archive.write("elapsed_seconds", at::tensor(cp.elapsed_seconds, at::kDouble));
  archive.write("network", c10::IValue(cp.network_json));
  archive.write("data_rng", cp.data_rng);
  archive.write("loss_rng", cp.loss_rng);
  archive.write("dropout_rng", cp.dropout_rng);
  const std::string tmp = path + ".tmp";
  try {
    archive.save_to(tmp);
  } catch (const c10::Error& e) {
    std::remove(tmp.c_str());
    throw Error(ErrorCode::kIoError,
                "cannot write checkpoint " + tmp + ": " + e.what_without_backtrace());
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) throw Error(ErrorCode::kIoError, "cannot rename " + tmp + " to " + path);
}

Checkpoint read_checkpoint(const std::string& path) {
  Checkpoint cp;
  cp.archive = std::make_shared<torch::serialize::InputArchive>();
  try {
    cp.archive->load_from(path);
    c10::IValue format, network;
    cp.archive->read("format", format);
    if (!format.isString() || format.toStringRef() != "flashmat-checkpoint/1") {
      throw Error(ErrorCode::kBadWeights, path + " is not a flashmat checkpoint");
    }
    cp.archive->read("network", network);
    cp.network_json = network.toStringRef();
    at::Tensor step, elapsed;
    cp.archive->read("step", step);
    cp.archive->read("elapsed_seconds", elapsed);
    cp.step = step.item<int64_t>();
    cp.elapsed_seconds = elapsed.item<double>();
    cp.archive->read("data_rng", cp.data_rng);
    cp.archive->read("loss_rng", cp.loss_rng);
    cp.archive->read("dropout_rng", cp.dropout_rng);
  } catch (const c10::Error& e) {
    throw Error(ErrorCode::kBadWeights,
                "cannot read checkpoint " + path + ": " + e.what_without_backtrace());
  }
  return cp;
}

void apply_checkpoint(const Checkpoint& cp, torch::nn::Module& model,
                      torch::optim::Optimizer& optimizer, const at::Device& device) {
  try {
    torch::serialize::InputArchive model_archive, optimizer_archive;
    cp.archive->read("model", model_archive);
    model.load(model_archive);
    model.to(device);
    cp.archive->read("optimizer", optimizer_archive);
    optimizer.load(optimizer_archive);
  } catch (const c10::Error& e) {
    throw Error(ErrorCode::kBadWeights,
                std::string("checkpoint does not match the model: ") + e.what_without_backtrace());
  }
}

// ---- Validation -------------------------------------------------------------------------

ValidationSet make_validation_set(const SynthConfig& config, int64_t samples, uint64_t seed) {
  ValidationSet set;
  if (samples <= 0) return set;
  EvalSet drawn = procedural_eval_set(config, samples, seed);
  set.photos = drawn.photos;
  set.maps = drawn.maps;
  at::Generator scene_gen = make_cpu_generator(seed + 1);
  set.scenes = sample_loss_scenes(samples, {}, scene_gen, at::kFloat);
  return set;
}

double validation_loss(UNetImpl& net, const ValidationSet& set, bool bf16,
                       const at::Device& device) {
  torch::NoGradGuard no_grad;
  const bool was_training = net.is_training();
  net.eval();
  double total = 0;
  const int64_t n = set.size();
  for (int64_t start = 0; start < n; start += 8) {
    const int64_t len = std::min<int64_t>(8, n - start);
    std::vector<LossScene> scenes;
    for (const auto& s : set.scenes) {
      LossScene part = s;
      part.camera.where = s.camera.where.narrow(0, start, len).to(device);
      part.light.emitter.where = s.light.emitter.where.narrow(0, start, len).to(device);
      part.light.intensity = s.light.intensity.narrow(0, start, len).to(device);
      scenes.push_back(part);
    }
    at::Tensor encoded;
    {
      ScopedCpuAutocast autocast(bf16);
      encoded = net.forward_linear(set.photos.narrow(0, start, len).to(device), false);
    }
    const Svbrdf target = set.maps.slice(start, len).to(at::TensorOptions(device));
    total += rendering_loss(decode_network(encoded), target, scenes).item<double>() * len;
  }
  net.train(was_training);
  return n ? total / n : 0;
}

// ---- Loss plot --------------------------------------------------------------------------

void plot_loss_curves(const std::string& path, const std::vector<std::pair<double, double>>& train,
                      const std::vector<std::pair<double, double>>& validation) {
  constexpr int kW = 760, kH = 460, kLeft = 80, kRight = 20, kTop = 40, kBottom = 60;
  cv::Mat img(kH, kW, CV_8UC3, cv::Scalar(255, 255, 255));
  double x_max = 1, y_min = 1e30, y_max = -1e30;
  for (const auto* series : {&train, &validation}) {
    for (const auto& [x, y] : *series) {
      if (!(y > 0) || !std::isfinite(y)) continue;
      x_max = std::max(x_max, x);
      y_min = std::min(y_min, y);
      y_max = std::max(y_max, y);
    }
  }
  if (y_min > y_max) y_min = 0.1, y_max = 1;
  double ly0 = std::log10(y_min), ly1 = std::log10(y_max);
  if (ly1 - ly0 < 0.1) ly0 -= 0.05, ly1 += 0.05;
  const double pad = 0.05 * (ly1 - ly0);
  ly0 -= pad;
  ly1 += pad;
  auto px = [&](double x) { return kLeft + int(std::lround(x / x_max * (kW - kLeft - kRight))); };
  auto py = [&](double y) {
    return kTop + int(std::lround((ly1 - std::log10(y)) / (ly1 - ly0) * (kH - kTop - kBottom)));
  };
  const cv::Scalar black(0, 0, 0), grey(200, 200, 200);
  const int font = cv::FONT_HERSHEY_SIMPLEX;
  char buf[32];
  for (int i = 0; i <= 5; ++i) {  // ticks and grid
    const double x = x_max * i / 5, ly = ly0 + (ly1 - ly0) * i / 5;
    cv::line(img, {px(x), kTop}, {px(x), kH - kBottom}, grey, 1);
    std::snprintf(buf, sizeof buf, "%.0f", x);
    cv::putText(img, buf, {px(x) - 15, kH - kBottom + 18}, font, 0.4, black, 1, cv::LINE_AA);
    const int y = py(std::pow(10.0, ly));
    cv::line(img, {kLeft, y}, {kW - kRight, y}, grey, 1);
    std::snprintf(buf, sizeof buf, "%.3g", std::pow(10.0, ly));
    cv::putText(img, buf, {8, y + 4}, font, 0.4, black, 1, cv::LINE_AA);
  }
  cv::rectangle(img, {kLeft, kTop}, {kW - kRight, kH - kBottom}, black, 1);
  cv::putText(img, "step", {kW / 2 - 15, kH - 15}, font, 0.5, black, 1, cv::LINE_AA);
  cv::putText(img, "loss (log scale)", {kLeft, kTop - 12}, font, 0.5, black, 1, cv::LINE_AA);
  const cv::Scalar blue(200, 80, 0), red(30, 30, 220);
  auto draw = [&](const std::vector<std::pair<double, double>>& series, const cv::Scalar& colour) {
    std::vector<cv::Point> pts;
    for (const auto& [x, y] : series) {
      if (y > 0 && std::isfinite(y)) pts.emplace_back(px(x), py(y));
    }
    if (pts.size() >= 2) cv::polylines(img, pts, false, colour, 2, cv::LINE_AA);
    for (const auto& p : pts) {
      if (pts.size() < 2 || &series == &validation) cv::circle(img, p, 3, colour, -1, cv::LINE_AA);
    }
  };
  draw(train, blue);
  draw(validation, red);
  cv::line(img, {kW - 190, kTop + 15}, {kW - 160, kTop + 15}, blue, 2);
  cv::putText(img, "train", {kW - 150, kTop + 20}, font, 0.5, black, 1, cv::LINE_AA);
  cv::line(img, {kW - 190, kTop + 35}, {kW - 160, kTop + 35}, red, 2);
  cv::putText(img, "validation", {kW - 150, kTop + 40}, font, 0.5, black, 1, cv::LINE_AA);
  if (!cv::imwrite(path, img)) throw Error(ErrorCode::kIoError, "cannot write " + path);
}

}  // namespace flashmat
