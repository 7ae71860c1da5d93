// The U-Net with a global-features track; see network.h for the layer list.
#include "flashmat/model/network.h"

#include <cmath>
#include <mutex>
#include <sstream>

#include <ATen/CPUGeneratorImpl.h>
#include <ATen/autocast_mode.h>
#include <nlohmann/json.hpp>

#include "flashmat/base/error.h"

namespace flashmat {
namespace F = torch::nn::functional;

const char* const kInputTransformDescription =
    "linear RGB x in [0,1] -> ((log(x+0.01)-log(0.01))/(log(1.01)-log(0.01)))*2-1";

namespace {

constexpr double kLeakySlope = 0.2;
constexpr double kNormEps = 1e-5;
constexpr int64_t kKernel = 4;
constexpr int kMultipliers[8] = {1, 2, 4, 8, 8, 8, 8, 8};

// The input [B,C,H,W] with two more channels: each pixel centre's x and y, -1 at the left and
// top edges to 1 at the right and bottom ones, in the input's dtype.
at::Tensor with_coordinates(const at::Tensor& input) {
  const int64_t b = input.size(0), h = input.size(2), w = input.size(3);
  const auto options = input.options();
  at::Tensor x = (at::arange(w, options) + 0.5) * (2.0 / double(w)) - 1.0;
  at::Tensor y = (at::arange(h, options) + 0.5) * (2.0 / double(h)) - 1.0;
  at::Tensor grid = at::stack({x.view({1, w}).expand({h, w}), y.view({h, 1}).expand({h, w})});
  return at::cat({input, grid.unsqueeze(0).expand({b, 2, h, w})}, 1);
}

std::string str(double v) {
  std::ostringstream out;
  out << v;
  return out.str();
}

}  // namespace

int64_t NetworkConfig::encoder_channels(int level) const {
  const int64_t base = std::max<int64_t>(1, std::llround(64.0 * width));
  return base * kMultipliers[level - 1];
}

void NetworkConfig::validate() const {
  auto fail = [](const std::string& what) {
    throw Error(ErrorCode::kInvalidArgument, "network config: " + what);
  };
  if (!(width > 0.0 && width <= 4.0)) fail("width must be in (0, 4], got " + str(width));
  if (depth < 2 || depth > 8) fail("depth must be in [2, 8], got " + std::to_string(depth));
  if (in_channels < 1 || in_channels > 64) fail("in_channels out of range");
  if (out_channels < 1 || out_channels > 64) fail("out_channels out of range");
  if (!(dropout >= 0.0 && dropout < 1.0)) fail("dropout must be in [0, 1)");
  for (double p : {prior_diffuse, prior_roughness, prior_specular}) {
    if (!(p > 0.0 && p < 1.0)) fail("output priors must be in (0, 1)");
  }
}

std::string describe_network(const NetworkConfig& c) {
  std::ostringstream s;
  s << "flashmat-unet width " << c.width << " depth " << c.depth;
  if (c.coordinates) s << " coordinates";
  return s.str();
}

std::string network_config_to_json(const NetworkConfig& c) {
  nlohmann::json j = {{"model", "flashmat-unet"},
                      {"width", c.width},
                      {"depth", c.depth},
                      {"in_channels", c.in_channels},
                      {"out_channels", c.out_channels},
                      {"dropout", c.dropout},
                      {"prior_diffuse", c.prior_diffuse},
                      {"prior_roughness", c.prior_roughness},
                      {"prior_specular", c.prior_specular}};
  // Written only when set, so that the configs (and checkpoints) of networks without it keep
  // their exact JSON.
  if (c.coordinates) j["coordinates"] = true;
  return j.dump();
}

NetworkConfig network_config_from_json(const std::string& text) {
  NetworkConfig c;
  try {
    const auto j = nlohmann::json::parse(text);
    if (!j.is_object() || j.value("model", std::string()) != "flashmat-unet") {
      throw Error(ErrorCode::kBadWeights, "architecture is not a flashmat-unet config");
    }
    c.width = j.at("width").get<double>();
    c.depth = j.at("depth").get<int>();
    c.in_channels = j.value("in_channels", c.in_channels);
    c.out_channels = j.value("out_channels", c.out_channels);
    c.dropout = j.value("dropout", c.dropout);
    c.prior_diffuse = j.value("prior_diffuse", c.prior_diffuse);
    c.prior_roughness = j.value("prior_roughness", c.prior_roughness);
    c.prior_specular = j.value("prior_specular", c.prior_specular);
    c.coordinates = j.value("coordinates", c.coordinates);
    c.validate();
  } catch (const nlohmann::json::exception& e) {
    throw Error(ErrorCode::kBadWeights, std::string("architecture config: ") + e.what());
  } catch (const Error& e) {
    if (e.code() == ErrorCode::kBadWeights) throw;
    throw Error(ErrorCode::kBadWeights, e.what());
  }
  return c;
}

at::Tensor network_input_transform(const at::Tensor& linear) {
  const double lo = std::log(0.01), hi = std::log(1.01);
  return (linear.clamp(0.0, 1.0).add(0.01).log_().sub_(lo).div_(hi - lo)).mul_(2.0).sub_(1.0);
}

bool cpu_has_native_bf16() {
#if defined(__x86_64__) || defined(__i386__)
  static const bool native = [] {
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx512bf16") != 0;
  }();
  return native;
#else
  return false;  // no fast path known to this build (aarch64 BF16 is not probed)
#endif
}

ScopedCpuAutocast::ScopedCpuAutocast(bool enable) : enable_(enable && cpu_has_native_bf16()) {
  if (!enable_) return;
  previous_ = at::autocast::is_cpu_enabled();
  previous_dtype_ = at::autocast::get_autocast_cpu_dtype();
  at::autocast::set_cpu_enabled(true);
  at::autocast::set_autocast_cpu_dtype(at::kBFloat16);
  at::autocast::increment_nesting();
}

ScopedCpuAutocast::~ScopedCpuAutocast() {
  if (!enable_) return;
  if (at::autocast::decrement_nesting() == 0) at::autocast::clear_cache();
  at::autocast::set_cpu_enabled(previous_);
  at::autocast::set_autocast_cpu_dtype(previous_dtype_);
}

void check_network_input(const NetworkConfig& config, const at::Tensor& input) {
  const int64_t s = config.stride();
  if (input.dim() != 4 || input.size(1) != config.in_channels) {
    throw Error(ErrorCode::kInvalidArgument, "network input must be [B," +
                                                 std::to_string(config.in_channels) +
                                                 ",H,W], got " + c10::str(input.sizes()));
  }
  if (input.size(0) < 1 || input.size(2) < s || input.size(3) < s || input.size(2) % s != 0 ||
      input.size(3) % s != 0) {
    throw Error(ErrorCode::kInvalidArgument,
                "network input height and width must be positive multiples of " +
                    std::to_string(s) + " (depth " + std::to_string(config.depth) + "), got " +
                    std::to_string(input.size(2)) + "x" + std::to_string(input.size(3)));
  }
}

// One layer. Encoder: [lrelu] conv4x4/2. Decoder: lrelu, upsample, conv4x4/1, conv4x4/1. Then
// optional instance norm, optional injection of the previous global vector, optional global
// update from the conv output's channel means, optional dropout.
struct UNetImpl::Layer : torch::nn::Module {
  bool decoder = false, activation = true, norm = true, dropout = false;
  torch::nn::Conv2d conv{nullptr}, conv2{nullptr};
  torch::nn::Linear inject{nullptr}, global{nullptr};
  at::Tensor norm_scale, norm_offset;

  at::Tensor forward(at::Tensor x, at::Tensor& g, bool drop, double p) {
    if (activation) x = at::leaky_relu(x, kLeakySlope);
    if (decoder) {
      x = at::upsample_nearest2d(x, {x.size(2) * 2, x.size(3) * 2});
      // TF "SAME" for an even kernel: 1 before, 2 after.
      x = conv(at::constant_pad_nd(x, {1, 2, 1, 2}, 0.0));
      x = conv2(at::constant_pad_nd(x, {1, 2, 1, 2}, 0.0));
    } else {
      x = conv(x);
    }
    at::Tensor mean;
    if (norm) {
      auto [var, m] = at::var_mean(x, {2, 3}, /*unbiased=*/false, /*keepdim=*/true);
      mean = m;
      // Normalise, scale, shift and inject in one pass: x * a + b.
      auto a = norm_scale.view({1, -1, 1, 1}) * (var.to(at::kFloat) + kNormEps).rsqrt();
      auto b = norm_offset.view({1, -1, 1, 1}) - m.to(at::kFloat) * a;
      if (inject) b = b + inject(g).to(at::kFloat).view({x.size(0), -1, 1, 1});
      x = at::addcmul(b.to(x.scalar_type()), x, a.to(x.scalar_type()));
    } else {
      if (global) mean = x.mean({2, 3}, /*keepdim=*/true);
      if (inject) x = x + inject(g).to(x.scalar_type()).view({x.size(0), -1, 1, 1});
    }
    if (global) {
      auto means = mean.flatten(1).to(g.scalar_type());
      g = at::selu(global(at::cat({g, means}, 1)));
    }
    if (dropout && drop) x = at::dropout(x, p, /*train=*/true);
    return x;
  }
};

UNetImpl::UNetImpl(const NetworkConfig& config) : config_(config) {
  config_.validate();
  const int depth = config_.depth;
  for (int k = 1; k <= depth; ++k) channels_.push_back(config_.encoder_channels(k));
  for (int j = 1; j < depth; ++j) channels_.push_back(config_.encoder_channels(depth - j));
  channels_.push_back(config_.out_channels);

  global_in_ = register_module(
      "global_in", torch::nn::Linear(torch::nn::LinearOptions(config_.in_channels, channels_[1])));
  const size_t count = channels_.size();
  for (size_t i = 0; i < count; ++i) {
    auto layer = std::make_shared<Layer>();
    const bool decoder = i >= static_cast<size_t>(depth);
    const int64_t out = channels_[i];
    int64_t in = i == 0 ? config_.first_layer_inputs() : channels_[i - 1];
    if (decoder && i > static_cast<size_t>(depth)) in += channels_[2 * depth - 1 - i];  // skip
    layer->decoder = decoder;
    layer->activation = i > 0;
    layer->norm = i > 0 && i != static_cast<size_t>(depth) - 1 && i != count - 1;
    layer->dropout = decoder && i - depth < 3 && i != count - 1 && config_.dropout > 0;
    using torch::nn::Conv2dOptions;
    if (decoder) {
      layer->conv = layer->register_module(
          "conv", torch::nn::Conv2d(Conv2dOptions(in, out, kKernel).bias(false)));
      layer->conv2 = layer->register_module(
          "conv2", torch::nn::Conv2d(Conv2dOptions(out, out, kKernel).bias(false)));
    } else {
      layer->conv = layer->register_module(
          "conv",
          torch::nn::Conv2d(Conv2dOptions(in, out, kKernel).stride(2).padding(1).bias(false)));
    }
    if (layer->norm) {
      layer->norm_scale = layer->register_parameter("norm_scale", torch::ones({out}));
      layer->norm_offset = layer->register_parameter("norm_offset", torch::zeros({out}));
    }
    if (i > 0) {
      layer->inject = layer->register_module(
          "inject", torch::nn::Linear(torch::nn::LinearOptions(out, out).bias(false)));
    }
    if (i > 0 && i + 1 < count) {
      layer->global = layer->register_module(
          "global_fc", torch::nn::Linear(torch::nn::LinearOptions(2 * out, channels_[i + 1])));
    }
    const std::string name =
        decoder ? "dec" + std::to_string(i - depth + 1) : "enc" + std::to_string(i + 1);
    layers_.push_back(register_module(name, layer));
  }
  output_prior_ = register_parameter("output_prior", torch::zeros({config_.out_channels}));
  initialize(0);
}

void UNetImpl::initialize(uint64_t seed) {
  torch::NoGradGuard no_grad;
  auto gen = at::make_generator<at::CPUGeneratorImpl>(seed);
  // Draw on the CPU in a fixed order, then copy, so every device gets the same weights.
  auto draw = [&](at::Tensor& t, double mean, double std) {
    auto cpu = at::empty(t.sizes(), at::TensorOptions(at::kFloat));
    cpu.normal_(mean, std, gen);
    t.copy_(cpu);
  };
  auto lecun = [&](torch::nn::Linear& fc, double scale) {
    draw(fc->weight, 0.0, scale * std::sqrt(1.0 / fc->weight.size(1)));
    if (fc->bias.defined()) fc->bias.zero_();
  };
  lecun(global_in_, 1.0);
  for (auto& layer : layers_) {
    draw(layer->conv->weight, 0.0, 0.02);
    if (layer->conv2) draw(layer->conv2->weight, 0.0, 0.02);
    if (layer->norm) {
      draw(layer->norm_scale, 1.0, 0.02);
      layer->norm_offset.zero_();
    }
    if (layer->inject) lecun(layer->inject, 0.01);
    if (layer->global) lecun(layer->global, 1.0);
  }
  output_prior_.zero_();
  if (config_.out_channels == 9) {
    // Pre-tanh values whose decode ((t+1)/2) is the prior; normal slopes stay 0 (flat).
    auto pre = [](double v) { return std::atanh(2.0 * v - 1.0); };
    const double d = pre(config_.prior_diffuse), r = pre(config_.prior_roughness),
                 s = pre(config_.prior_specular);
    const float values[9] = {0,        0,        float(d), float(d), float(d),
                             float(r), float(s), float(s), float(s)};
    output_prior_.copy_(torch::from_blob(const_cast<float*>(values), {9}, at::kFloat));
  }
}

at::Tensor UNetImpl::forward(const at::Tensor& input, c10::optional<bool> dropout) {
  check_network_input(config_, input);
  const bool drop = dropout.value_or(is_training());
  const int depth = config_.depth;
  at::Tensor g = at::selu(global_in_(input.mean({2, 3})));
  std::vector<at::Tensor> skips;
  at::Tensor x = config_.coordinates ? with_coordinates(input) : input;
  for (int i = 0; i < depth; ++i) {
    x = layers_[i]->forward(x, g, drop, config_.dropout);
    skips.push_back(x);
  }
  for (int j = 0; j < depth; ++j) {
    if (j > 0) x = at::cat({x, skips[depth - 1 - j]}, 1);
    x = layers_[depth + j]->forward(x, g, drop, config_.dropout);
  }
  // The last step in float: bf16 would round the decoded maps to ~0.4 %.
  return at::tanh(x.to(at::kFloat) + output_prior_.to(at::kFloat).view({1, -1, 1, 1}));
}

at::Tensor UNetImpl::forward_linear(const at::Tensor& linear, c10::optional<bool> dropout) {
  return forward(network_input_transform(linear), dropout);
}

Svbrdf UNetImpl::predict(const at::Tensor& linear, c10::optional<bool> dropout) {
  return decode_network(forward_linear(linear, dropout).to(at::kFloat));
}

int64_t UNetImpl::parameter_count() const {
  int64_t n = 0;
  for (const auto& p : parameters()) n += p.numel();
  return n;
}

}  // namespace flashmat
