// Predictor over a loaded UNet; see inference.h.
#include "flashmat/model/inference.h"

#include <algorithm>
#include <chrono>
#include <filesystem>

#include "flashmat/base/error.h"
#include "flashmat/base/memory.h"
#include "flashmat/maps/dihedral.h"
#include "flashmat/model/network.h"
#include "flashmat/model/weights.h"
#include "flashmat/refine/upsample.h"

namespace flashmat {
namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

// Immutable after construction; `predict` only reads the module (see inference.h).
class NetworkPredictor final : public Predictor {
 public:
  NetworkPredictor(UNet net, bool trained, std::string description, at::Device device, bool bf16,
                   int symmetries, int64_t network_resolution)
      : net_(std::move(net)),
        trained_(trained),
        description_(std::move(description)),
        device_(device),
        bf16_(bf16 && device.is_cpu()),
        symmetries_(symmetries),
        network_resolution_(network_resolution) {
    net_->eval();
    net_->to(device_);
  }

  Prediction predict(const at::Tensor& linear_input, int symmetries, int refine) const override {
    const int count = passes(symmetries);
    const std::optional<RefineOptions> refinement = refinement_for(refine);
    if (refinement && (linear_input.dim() != 4 || linear_input.size(0) != 1)) {
      throw Error(ErrorCode::kInvalidArgument, "refinement takes one photo [1,3,H,W] at a time");
    }
    if (!upsampled(linear_input)) {
      Prediction p = run(linear_input, /*dropout=*/false, count);
      if (refinement) refine_prediction(p, *refinement);
      return p;
    }
    // A high-resolution photo: the network at its own resolution (refined there, against the
    // photo it saw), then the maps upsampled guided by the full photo (upsample.h).
    const auto t0 = Clock::now();
    at::NoGradGuard no_grad;
    const at::Tensor full = linear_input.to(at::kCPU, at::kFloat).clamp(0.0, 1.0);
    Prediction p = run(reduce_photo(full, network_resolution_, network_resolution_),
                       /*dropout=*/false, count);
    if (refinement) refine_prediction(p, *refinement);
    const auto t1 = Clock::now();
    p.maps = upsample_maps(p.maps, full);
    p.input = full;
    p.timings.upsample_ms = ms_since(t1);
    p.timings.total_ms = ms_since(t0);
    return p;
  }

  Prediction predict_photo(const std::vector<uint8_t>& bytes, const PhotoOptions& photo_options,
                           int symmetries, int refine) const override {
    // Refuse bad counts before decoding the photo.
    const int count = passes(symmetries);
    refinement_for(refine);
    const auto t0 = Clock::now();
    PreparedPhoto prepared = prepare_photo(bytes, photo_options);
    const double prepare_ms = ms_since(t0);
    Prediction p = predict(image_to_tensor(prepared.linear), count, refine);
    p.photo = prepared.info;
    p.timings.prepare_ms = prepare_ms;
    p.timings.total_ms += prepare_ms;
    return p;
  }

  Prediction predict_with_uncertainty(const at::Tensor& linear_input, int samples,
                                      at::Tensor* uncertainty) const override {
    if (samples < 2 || samples > 64) {
      throw Error(ErrorCode::kInvalidArgument,
                  "uncertainty samples must be in [2, 64], got " + std::to_string(samples));
    }
    std::vector<at::Tensor> unit;
    Prediction first;
    for (int i = 0; i < samples; ++i) {
      Prediction p = run(linear_input, /*dropout=*/true, symmetries_);
      unit.push_back(to_unit_interval(p.maps));
      if (i == 0) first = std::move(p);
    }
    at::NoGradGuard no_grad;
    const at::Tensor stack = at::stack(unit, 0);  // [S,B,10,H,W]
    first.maps = from_unit_interval(stack.mean(0));
    if (uncertainty) *uncertainty = stack.std(0, /*unbiased=*/true).mean(1, /*keepdim=*/true);
    return first;
  }

  bool trained() const override { return trained_; }
  std::string description() const override { return description_; }
  int64_t input_stride() const override { return net_->config().stride(); }

 private:
  // Whether `input` is made at the network's resolution and upsampled: one square photo whose
  // side is a larger multiple of it.
  bool upsampled(const at::Tensor& input) const {
    return network_resolution_ > 0 && input.dim() == 4 && input.size(0) == 1 &&
           input.size(2) == input.size(3) && input.size(2) > network_resolution_ &&
           input.size(2) % network_resolution_ == 0;
  }

  // The refinement a call's `refine` asks for: none for 0, else its checked options.
  static std::optional<RefineOptions> refinement_for(int refine) {
    if (refine == 0) return std::nullopt;
    return refine_options_for_renders(refine);  // throws Error(kInvalidArgument) when bad
  }

  // The network's maps of `p` refined against the photo it saw (refine.h).
  static void refine_prediction(Prediction& p, const RefineOptions& options) {
    const auto t0 = Clock::now();
    std::vector<RefineReport> reports;
    p.maps = refine_maps(p.maps, p.input, options, &reports);
    p.refinement = reports.at(0);
    p.timings.refine_ms = ms_since(t0);
    p.timings.total_ms += p.timings.refine_ms;
  }

  // The count for one call: the loaded default for 0, else checked.
  int passes(int symmetries) const {
    if (symmetries == 0) return symmetries_;
    symmetry_codes(symmetries);  // throws Error(kInvalidArgument) for anything but 1, 2, 4, 8
    return symmetries;
  }

  Prediction run(const at::Tensor& linear_input, bool dropout, int symmetries) const {
    const auto t0 = Clock::now();
    check_network_input(net_->config(), linear_input);
    if (!linear_input.is_floating_point()) {
      throw Error(ErrorCode::kInvalidArgument, "input image must be a floating-point tensor");
    }
    at::NoGradGuard no_grad;
    Prediction out;
    out.input = linear_input.to(at::kCPU, at::kFloat).clamp(0.0, 1.0);
    if (symmetries == 1) {
      at::Tensor encoded;
      {
        ScopedCpuAutocast autocast(bf16_);
        encoded = net_.ptr()->forward_linear(out.input.to(device_), dropout);
      }
      const auto t1 = Clock::now();
      out.maps = mend_edge_texels(decode_network(encoded.to(at::kCPU, at::kFloat)));
      out.timings.inference_ms = std::chrono::duration<double, std::milli>(t1 - t0).count();
      out.timings.decode_ms = ms_since(t1);
    } else {
      out.maps = predict_symmetrised(net_, out.input.to(device_), symmetries, bf16_, dropout)
                     .to(at::TensorOptions(at::kCPU).dtype(at::kFloat));
      out.timings.inference_ms = ms_since(t0);  // decoding is inside the passes
    }
    out.timings.total_ms = ms_since(t0);
    return out;
  }

  UNet net_;
  bool trained_;
  std::string description_;
  at::Device device_;
  bool bf16_;
  int symmetries_;
  int64_t network_resolution_;
};

}  // namespace

std::unique_ptr<Predictor> Predictor::load(const PredictorOptions& options) {
  if (options.device != "cpu" && options.device.rfind("cuda", 0) != 0) {
    throw Error(ErrorCode::kInvalidArgument,
                "device must be \"cpu\" or \"cuda\", got \"" + options.device + "\"");
  }
  if (options.device != "cpu" && !torch::cuda::is_available()) {
    throw Error(ErrorCode::kUnsupported,
                "device " + options.device + " requested but this build has no usable CUDA");
  }
  if (options.threads < 0) {
    throw Error(ErrorCode::kInvalidArgument, "threads must be >= 0");
  }
  symmetry_codes(options.symmetries);  // refuses a count other than 1, 2, 4, 8
  if (options.threads > 0) at::set_num_threads(options.threads);
  if (options.keep_memory) keep_freed_memory();
  const at::Device device(options.device);

  const std::string path = options.model_path.empty() ? FLASHMAT_DEFAULT_MODEL : options.model_path;
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) {
    if (!options.allow_untrained) {
      throw Error(ErrorCode::kIoError, "model file " + path +
                                           " not found (train one with "
                                           "flashmat-train, or allow the untrained fallback)");
    }
    NetworkConfig config;
    config.width = options.untrained_width;
    UNet net(config);
    net->initialize(options.untrained_seed);
    // Names, not paths: descriptions reach API clients, who have no business with the
    // server's file system.
    std::string description = "untrained " + describe_network(config) + " (seed " +
                              std::to_string(options.untrained_seed) + "; no model " +
                              std::filesystem::path(path).filename().string() + ")";
    return std::make_unique<NetworkPredictor>(std::move(net), false, std::move(description), device,
                                              options.bf16, options.symmetries,
                                              options.network_resolution);
  }
  ModelInfo info;
  UNet net = load_model(path, &info);
  std::string steps = std::to_string(info.total_steps()) + " steps";
  if (info.steps_before > 0) {
    steps += " (" + std::to_string(info.steps_before) + " + " +
             std::to_string(info.training_steps) + " fine-tuning)";
  }
  std::string description = std::filesystem::path(path).stem().string() + ": " +
                            describe_network(info.config) + ", " + steps;
  if (!info.generator_version.empty()) description += ", data " + info.generator_version;
  return std::make_unique<NetworkPredictor>(std::move(net), true, std::move(description), device,
                                            options.bf16, options.symmetries,
                                            options.network_resolution);
}

std::vector<int> symmetry_codes(int symmetries) {
  switch (symmetries) {
    case 1:
      return {0};
    case 2:
      return {0, 3};
    case 4:
      return {0, 3, 5, 6};
    case 8:
      return {0, 1, 2, 3, 4, 5, 6, 7};
    default:
      throw Error(ErrorCode::kInvalidArgument,
                  "symmetries must be 1, 2, 4 or 8, got " + std::to_string(symmetries));
  }
}

Svbrdf predict_symmetrised(const UNet& net, const at::Tensor& photos, int symmetries, bool bf16,
                           bool dropout) {
  const std::vector<int> codes = symmetry_codes(symmetries);
  at::NoGradGuard no_grad;
  const int64_t batch = photos.size(0);
  // Several turned copies go through the network as one batch: at one photo a batch of 1
  // leaves threads idle in the small deep layers. Capped at 4 rows per pass to bound memory.
  const size_t per_pass = std::max<int64_t>(1, 4 / std::max<int64_t>(1, batch));
  Svbrdf sum;
  for (size_t first = 0; first < codes.size(); first += per_pass) {
    const size_t last = std::min(codes.size(), first + per_pass);
    std::vector<at::Tensor> inputs;
    std::vector<int> back;  // per output row: the transform that turns its maps back
    for (size_t k = first; k < last; ++k) {
      inputs.push_back(codes[k] == 0 ? photos : apply_dihedral_image(photos, codes[k]));
      back.insert(back.end(), batch, inverse_dihedral(codes[k]));
    }
    at::Tensor encoded;
    {
      ScopedCpuAutocast autocast(bf16 && photos.device().is_cpu());
      encoded = net.ptr()->forward_linear(
          inputs.size() == 1 ? inputs[0].contiguous() : at::cat(inputs, 0), dropout);
    }
    Svbrdf maps = decode_network(encoded.to(at::kFloat));
    if (codes.size() == 1) return mend_edge_texels(maps);
    maps = apply_dihedral(maps, back);
    // Sum the copies: rows [k * batch, (k + 1) * batch) are copy k.
    for (size_t k = 0; k < last - first; ++k) {
      Svbrdf part = maps.slice(int64_t(k) * batch, batch);
      sum = sum.normal.defined()
                ? Svbrdf{sum.normal + part.normal, sum.diffuse + part.diffuse,
                         sum.roughness + part.roughness, sum.specular + part.specular}
                : part;
    }
  }
  const double n = double(codes.size());
  return mend_edge_texels(
      {unit_length(sum.normal, 1e-6), sum.diffuse / n, sum.roughness / n, sum.specular / n});
}

at::Tensor image_to_tensor(const cv::Mat& rgb_linear) {
  if (rgb_linear.empty() || rgb_linear.type() != CV_32FC3) {
    throw Error(ErrorCode::kInvalidArgument, "image must be a non-empty CV_32FC3 matrix");
  }
  cv::Mat m = rgb_linear.isContinuous() ? rgb_linear : rgb_linear.clone();
  at::Tensor hwc = at::from_blob(m.data, {m.rows, m.cols, 3}, at::kFloat);
  return hwc.permute({2, 0, 1}).unsqueeze(0).contiguous();  // the copy owns its memory
}

}  // namespace flashmat
