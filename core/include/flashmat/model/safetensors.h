// The safetensors container without tensors: parses and checks a file's header and data layout
// (https://github.com/huggingface/safetensors: 8-byte little-endian header length, a JSON
// header, then the raw data). weights.h builds tensors on top of it; this part needs no torch,
// so it can be fuzzed and reused on its own.
//
// Contract: parse_safetensors_layout either returns a layout in which every tensor's bytes lie
// inside the data, exactly cover it (no holes, overlaps or trailing bytes) and match its shape
// and dtype, or throws Error(kBadWeights) naming `origin` and the problem. It never reads
// outside `bytes`. Thread-safe (no state).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace flashmat {

enum class WeightsDtype { kF32, kF16, kBF16 };

// "F32", "F16", "BF16".
const char* weights_dtype_name(WeightsDtype dtype);
// Parses "F32"/"f32"/"fp32"/"float32", "F16"/"fp16", "BF16"; throws Error(kInvalidArgument).
WeightsDtype parse_weights_dtype(const std::string& name);
inline size_t weights_dtype_bytes(WeightsDtype d) { return d == WeightsDtype::kF32 ? 4 : 2; }
// "[2,3,4]", for messages.
std::string shape_text(const std::vector<int64_t>& shape);

struct SafetensorsEntry {
  std::string name;
  WeightsDtype dtype = WeightsDtype::kF32;
  std::vector<int64_t> shape;
  uint64_t begin = 0, end = 0;  // byte range within the data
};

struct SafetensorsLayout {
  std::map<std::string, std::string> metadata;
  std::vector<SafetensorsEntry> entries;  // in data order
  uint64_t data_offset = 0;               // where the data starts in the file
};

SafetensorsLayout parse_safetensors_layout(const std::string& bytes,
                                           const std::string& origin = "weights");

}  // namespace flashmat
