// Weights files in the safetensors format (https://github.com/huggingface/safetensors), written
// and read by hand: 8-byte little-endian header length N, N bytes of JSON
// {"name": {"dtype": "F16", "shape": [..], "data_offsets": [begin, end]}, ...,
//  "__metadata__": {"key": "string", ...}}, then the raw little-endian data, row-major.
// Storage dtypes F32, F16 and BF16; tensors come back as float32 on the CPU.
//
// Reading validates everything a damaged or foreign file could get wrong (header length, JSON,
// dtype, shape, offsets inside the buffer and covering it without holes or overlaps) and
// loading into a module checks every name and shape; each refusal is
// Error(kBadWeights) naming the tensor and what was expected versus found.
//
// A model file is a UNet's parameters plus metadata: "format" = "flashmat-unet/1",
// "architecture" (network_config_to_json), "input_transform", "training_steps",
// "training_steps_before" (fine-tunes only), "generator_version", "evaluation" (JSON),
// "description".
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include <ATen/ATen.h>

#include "flashmat/model/network.h"
#include "flashmat/model/safetensors.h"  // the container, the dtypes

namespace flashmat {

using NamedTensors = std::vector<std::pair<std::string, at::Tensor>>;

struct WeightsFile {
  NamedTensors tensors;  // float32, CPU, in the file's data order
  std::map<std::string, std::string> metadata;
  WeightsDtype storage = WeightsDtype::kF32;  // dtype of the first tensor (all, for our files)

  // Null when absent.
  const at::Tensor* find(const std::string& name) const;
};

// The whole file as bytes, tensors converted to `storage`. Names must be unique and non-empty
// and must not be "__metadata__"; throws Error(kInvalidArgument) otherwise.
std::string encode_safetensors(const NamedTensors& tensors,
                               const std::map<std::string, std::string>& metadata,
                               WeightsDtype storage = WeightsDtype::kF32);
// Parses bytes; `origin` (a path) prefixes error messages. Throws Error(kBadWeights).
WeightsFile decode_safetensors(const std::string& bytes, const std::string& origin = "weights");

// Writes atomically (temporary file + rename); throws Error(kIoError).
void write_safetensors(const std::string& path, const NamedTensors& tensors,
                       const std::map<std::string, std::string>& metadata,
                       WeightsDtype storage = WeightsDtype::kF32);
// Throws Error(kIoError) when unreadable, Error(kBadWeights) when malformed.
WeightsFile read_safetensors(const std::string& path);

// Every parameter and buffer of a module with its dotted name (copies on the CPU, float32).
NamedTensors module_tensors(const torch::nn::Module& module);
// Copies the file's tensors into the module's parameters and buffers (converting dtype and
// device). Refuses a missing name, an unexpected name, or a shape mismatch.
void load_module_tensors(torch::nn::Module& module, const WeightsFile& file,
                         const std::string& origin = "weights");

struct ModelInfo {
  NetworkConfig config;
  int64_t training_steps = 0;  // of the run that wrote the file
  // A fine-tune's init weights' own total: the model trained total_steps() in all.
  int64_t steps_before = 0;
  std::string generator_version;             // version of the data generator it was trained on
  std::string evaluation;                    // JSON with evaluation results, "" when none
  std::string description;                   // free text (e.g. the training command)
  std::map<std::string, std::string> extra;  // any other metadata, kept on round trips

  int64_t total_steps() const { return steps_before + training_steps; }
};

// Saves a network with its metadata, atomically. F16 halves the size (the paper network is
// ~80 M parameters: 320 MB in F32, 160 MB in F16; width 0.5 is ~40 MB in F16).
void save_model(const std::string& path, UNet& net, const ModelInfo& info,
                WeightsDtype storage = WeightsDtype::kF16);
// Builds the network its metadata describes and loads it (CPU, float32, eval mode).
UNet load_model(const std::string& path, ModelInfo* info = nullptr);
// The metadata of an already-read file, checked (format, architecture, step counts); throws
// Error(kBadWeights) naming `origin`.
ModelInfo model_info(const WeightsFile& file, const std::string& origin);
// The same from an already-read file.
UNet model_from_weights(const WeightsFile& file, const std::string& origin, ModelInfo* info);

}  // namespace flashmat
