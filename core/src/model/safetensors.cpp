// The safetensors header and layout checks; see safetensors.h. No torch here.
#include "flashmat/model/safetensors.h"

#include <algorithm>
#include <cctype>
#include <cstring>

#include <nlohmann/json.hpp>

#include "flashmat/base/error.h"

namespace flashmat {
namespace {

constexpr uint64_t kMaxHeaderBytes = 100u << 20;  // the reference implementation's limit

[[noreturn]] void bad(const std::string& origin, const std::string& what) {
  throw Error(ErrorCode::kBadWeights, origin + ": " + what);
}

WeightsDtype entry_dtype(const std::string& name, const std::string& where,
                         const std::string& origin) {
  if (name == "F32") return WeightsDtype::kF32;
  if (name == "F16") return WeightsDtype::kF16;
  if (name == "BF16") return WeightsDtype::kBF16;
  bad(origin, where + "unsupported dtype " + name + " (expected F32, F16 or BF16)");
}

SafetensorsEntry parse_entry(const std::string& name, const nlohmann::json& entry,
                             uint64_t data_size, const std::string& origin) {
  const std::string where = "tensor '" + name + "': ";
  if (!entry.is_object() || !entry.contains("dtype") || !entry.contains("shape") ||
      !entry.contains("data_offsets")) {
    bad(origin, where + "entry needs dtype, shape and data_offsets");
  }
  if (!entry["dtype"].is_string()) bad(origin, where + "dtype is not a string");
  SafetensorsEntry e;
  e.name = name;
  const std::string dtype_name = entry["dtype"].get<std::string>();
  e.dtype = entry_dtype(dtype_name, where, origin);

  const auto& shape_json = entry["shape"];
  if (!shape_json.is_array() || shape_json.size() > 8) bad(origin, where + "bad shape");
  uint64_t numel = 1;
  for (const auto& d : shape_json) {
    if (!d.is_number_unsigned()) bad(origin, where + "shape entries must be non-negative integers");
    const uint64_t v = d.get<uint64_t>();
    if (v > data_size || (v && numel > data_size / v)) bad(origin, where + "shape too large");
    numel *= v;
    e.shape.push_back(static_cast<int64_t>(v));
  }
  const auto& offsets = entry["data_offsets"];
  if (!offsets.is_array() || offsets.size() != 2 || !offsets[0].is_number_unsigned() ||
      !offsets[1].is_number_unsigned()) {
    bad(origin, where + "data_offsets must be two non-negative integers");
  }
  e.begin = offsets[0].get<uint64_t>();
  e.end = offsets[1].get<uint64_t>();
  if (e.begin > e.end || e.end > data_size) {
    bad(origin, where + "data_offsets [" + std::to_string(e.begin) + ", " + std::to_string(e.end) +
                    "] outside the " + std::to_string(data_size) + "-byte data (truncated?)");
  }
  const uint64_t need = numel * weights_dtype_bytes(e.dtype);
  if (e.end - e.begin != need) {
    bad(origin, where + "shape " + shape_text(e.shape) + " " + dtype_name + " needs " +
                    std::to_string(need) + " bytes, offsets give " +
                    std::to_string(e.end - e.begin));
  }
  return e;
}

}  // namespace

const char* weights_dtype_name(WeightsDtype d) {
  switch (d) {
    case WeightsDtype::kF32:
      return "F32";
    case WeightsDtype::kF16:
      return "F16";
    case WeightsDtype::kBF16:
      return "BF16";
  }
  return "?";
}

WeightsDtype parse_weights_dtype(const std::string& name) {
  std::string n = name;
  std::transform(n.begin(), n.end(), n.begin(), [](unsigned char c) { return std::tolower(c); });
  if (n == "f32" || n == "fp32" || n == "float32") return WeightsDtype::kF32;
  if (n == "f16" || n == "fp16" || n == "float16") return WeightsDtype::kF16;
  if (n == "bf16" || n == "bfloat16") return WeightsDtype::kBF16;
  throw Error(ErrorCode::kInvalidArgument,
              "unknown weights dtype '" + name + "' (expected F32, F16 or BF16)");
}

std::string shape_text(const std::vector<int64_t>& shape) {
  std::string s = "[";
  for (size_t i = 0; i < shape.size(); ++i) s += (i ? "," : "") + std::to_string(shape[i]);
  return s + "]";
}

SafetensorsLayout parse_safetensors_layout(const std::string& bytes, const std::string& origin) {
  if (bytes.size() < 8)
    bad(origin,
        "file too short for a safetensors header (" + std::to_string(bytes.size()) + " bytes)");
  uint64_t n = 0;
  std::memcpy(&n, bytes.data(), 8);  // little-endian hosts only (weights.cpp asserts it)
  if (n < 2 || n > kMaxHeaderBytes || n > bytes.size() - 8) {
    bad(origin, "header length " + std::to_string(n) + " is not plausible for a file of " +
                    std::to_string(bytes.size()) + " bytes (truncated or not safetensors)");
  }
  if (bytes[8] != '{') bad(origin, "header does not start with '{' (not safetensors)");
  nlohmann::json header;
  try {
    header = nlohmann::json::parse(bytes.begin() + 8, bytes.begin() + 8 + int64_t(n));
  } catch (const nlohmann::json::exception& e) {
    bad(origin, std::string("header is not valid JSON: ") + e.what());
  }
  if (!header.is_object()) bad(origin, "header is not a JSON object");

  SafetensorsLayout layout;
  layout.data_offset = 8 + n;
  const uint64_t data_size = bytes.size() - layout.data_offset;
  for (const auto& [name, entry] : header.items()) {
    if (name == "__metadata__") {
      if (!entry.is_object()) bad(origin, "__metadata__ is not an object");
      for (const auto& [k, v] : entry.items()) {
        if (!v.is_string()) bad(origin, "metadata '" + k + "' is not a string");
        layout.metadata[k] = v.get<std::string>();
      }
      continue;
    }
    layout.entries.push_back(parse_entry(name, entry, data_size, origin));
  }
  // The data must be covered exactly: no holes, no overlaps, nothing trailing.
  std::stable_sort(layout.entries.begin(), layout.entries.end(),
                   [](const SafetensorsEntry& a, const SafetensorsEntry& b) {
                     return a.begin != b.begin ? a.begin < b.begin : a.end < b.end;
                   });
  uint64_t cursor = 0;
  for (const auto& e : layout.entries) {
    if (e.begin != cursor) {
      bad(origin, "tensor '" + e.name + "' starts at byte " + std::to_string(e.begin) +
                      ", expected " + std::to_string(cursor) + " (overlapping or missing data)");
    }
    cursor = e.end;
  }
  if (cursor != data_size) {
    bad(origin, std::to_string(data_size - cursor) + " trailing bytes after the last tensor");
  }
  return layout;
}

}  // namespace flashmat
