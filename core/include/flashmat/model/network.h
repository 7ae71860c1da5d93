// The paper's network: a U-Net with a global-features track (Deschaintre et al. 2018, see
// docs/conventions.md). It maps a linear flash photo to the 9-channel encoding of svbrdf.h.
// Parameters are registered under stable names ("enc1.conv.weight", "enc2.global_fc.bias", ...):
// they are the tensor names of the safetensors weights files (weights.h).
//
// Layer by layer (C = channels, c(k) = channels of layer k):
//   input -> log transform -> [-1,1]; g = SELU(FC(mean_hw(input)))  (dimension c(2))
//   enc1: conv4x4/2 (no activation, no norm, no injection); with `coordinates`, its input
//     also has two channels holding each pixel's x and y in [-1,1] (see NetworkConfig)
//   enc2..enc(D-1): lrelu 0.2, conv4x4/2, instance norm, + inject(g); g = SELU(FC(g, mean_hw))
//   encD: lrelu, conv4x4/2, + inject(g); g = SELU(FC(g, mean_hw))
//   dec1..dec(D-1): cat skip (not dec1), lrelu, upsample x2 nearest, conv4x4/1, conv4x4/1
//     (TF "SAME": pad 1 before, 2 after), instance norm, + inject(g), dropout 0.5 on the three
//     coarsest; g = SELU(FC(g, mean_hw))
//   decD: cat skip, lrelu, upsample, two convs to 9 channels, + inject(g), + output prior, tanh
// `mean_hw` is the per-channel mean of the layer's conv output before normalisation; `inject`
// is a bias-free FC broadcast over the pixels. D = depth (8 in the paper).
//
// Deviation from the paper (documented in docs/conventions.md): a learned per-channel output
// bias ("output_prior", added before the tanh) initialised so that the untrained network
// decodes to a plausible material (diffuse 0.3, roughness 0.5, specular 0.04, flat normal)
// instead of 0.5 everywhere (specular 0.5 is a metal). It is an ordinary trainable parameter.
//
// Thread safety: a constructed UNet may run `forward` from several threads at once when no
// thread mutates it (no training step, no `train()`/`eval()` switch) during those calls.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <torch/nn/module.h>
#include <torch/nn/modules/linear.h>
#include <torch/nn/pimpl.h>

#include "flashmat/maps/svbrdf.h"

namespace flashmat {

struct NetworkConfig {
  double width = 1.0;  // channel multiplier: 1.0 = the paper's 64 base filters
  int depth = 8;  // encoder levels (= decoder levels), 2..8; inputs must be multiples of 2^depth
  int in_channels = 3;   // linear RGB photo
  int out_channels = 9;  // the svbrdf.h encoding
  double dropout = 0.5;  // on the three coarsest decoder layers, training only
  // Give the first layer each pixel's position (x, y in [-1,1] across the image; "CoordConv",
  // Liu et al. 2018). Under a flash at the lens, how a tilt or a glossy lobe shows in a pixel
  // depends on where the pixel is relative to the camera axis, which convolutions alone can
  // only infer from the image. Off in the paper's network and in weights without the field.
  bool coordinates = false;
  // Initial output after decoding (see "output_prior" above); normal starts flat.
  double prior_diffuse = 0.3;
  double prior_roughness = 0.5;
  double prior_specular = 0.04;

  // Output channels of encoder level k (1-based): base * (1, 2, 4, 8, 8, 8, 8, 8)[k-1].
  int64_t encoder_channels(int level) const;
  // Inputs must have height and width divisible by this (2^depth).
  int64_t stride() const { return int64_t{1} << depth; }
  // Channels the first layer reads: the photo's, then the two coordinates when asked for.
  int64_t first_layer_inputs() const { return in_channels + (coordinates ? 2 : 0); }
  // Throws Error(kInvalidArgument) for out-of-range fields.
  void validate() const;
};

// JSON object for the weights metadata ("architecture") and back. The parser throws
// Error(kBadWeights) on malformed or out-of-range values.
std::string network_config_to_json(const NetworkConfig& config);
NetworkConfig network_config_from_json(const std::string& json);
// "flashmat-unet width W depth D" (+ " coordinates"), for logs and the service's model
// description.
std::string describe_network(const NetworkConfig& config);

// The paper's input transform of a linear image (any shape, values clamped to [0,1]):
// ((log(x+0.01) - log(0.01)) / (log(1.01) - log(0.01))) * 2 - 1, in [-1,1].
at::Tensor network_input_transform(const at::Tensor& linear);
// Human-readable description of the same, stored in the weights metadata.
extern const char* const kInputTransformDescription;

class UNetImpl : public torch::nn::Module {
 public:
  explicit UNetImpl(const NetworkConfig& config = {});

  // Network input (already log-transformed, in [-1,1]) [B,C,H,W] -> tanh output [B,9,H,W].
  // Dropout follows is_training() unless `dropout` says otherwise (true: Monte Carlo sampling,
  // which does not mutate the module, so it is safe from concurrent threads).
  at::Tensor forward(const at::Tensor& input, c10::optional<bool> dropout = c10::nullopt);
  // Linear image in [0,1] -> tanh output: applies network_input_transform first. Use this
  // everywhere so training, evaluation and inference agree on the input.
  at::Tensor forward_linear(const at::Tensor& linear, c10::optional<bool> dropout = c10::nullopt);
  // Linear image -> decoded maps (decode_network of forward_linear).
  Svbrdf predict(const at::Tensor& linear, c10::optional<bool> dropout = c10::nullopt);

  const NetworkConfig& config() const { return config_; }
  // Output channels of every layer: depth encoder layers, then depth decoder layers.
  const std::vector<int64_t>& layer_channels() const { return channels_; }
  int64_t parameter_count() const;

  // Re-draws every parameter from the paper's initialisation with a fixed seed (the same seed
  // gives the same weights on any thread). The constructor calls it with seed 0.
  void initialize(uint64_t seed);

 private:
  struct Layer;  // one encoder or decoder layer (network.cpp)
  NetworkConfig config_;
  std::vector<int64_t> channels_;
  std::vector<std::shared_ptr<Layer>> layers_;  // registered as enc1..encD, dec1..decD
  torch::nn::Linear global_in_{nullptr};        // input mean -> first global vector
  at::Tensor output_prior_;                     // [9] added before the tanh
};
TORCH_MODULE(UNet);

// Whether the CPU does bf16 arithmetic natively (AVX512-BF16; every AMX CPU has it too).
// Without it oneDNN runs bf16 convolutions in a reference implementation, about 10x slower
// than float32, so bf16 autocast is then a loss, never a gain: ScopedCpuAutocast leaves it off.
bool cpu_has_native_bf16();

// Runs the enclosed torch calls with CPU bf16 autocast on the calling thread only (autocast
// state is thread-local) when `enable` and the CPU has native bf16 (cpu_has_native_bf16; else
// it does nothing and the calls run in float32); restores the previous state and clears the
// autocast weight cache on exit. Convolutions and linear layers then run in bf16 (oneDNN); the
// network keeps its statistics and output in float32.
class ScopedCpuAutocast {
 public:
  explicit ScopedCpuAutocast(bool enable);
  ~ScopedCpuAutocast();
  ScopedCpuAutocast(const ScopedCpuAutocast&) = delete;
  ScopedCpuAutocast& operator=(const ScopedCpuAutocast&) = delete;

 private:
  bool enable_;
  bool previous_ = false;
  c10::ScalarType previous_dtype_ = c10::ScalarType::BFloat16;
};


// Shape check for a network input: [B, in_channels, H, W] with H and W multiples of the
// stride. Throws Error(kInvalidArgument) naming the offending size.
void check_network_input(const NetworkConfig& config, const at::Tensor& input);

}  // namespace flashmat
