// safetensors reading and writing, and model files; see weights.h.
#include "flashmat/model/weights.h"

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "flashmat/base/error.h"
#include "flashmat/base/file_io.h"

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__,
              "safetensors data is little-endian; this code copies host bytes");

namespace flashmat {
namespace {

constexpr const char* kFormat = "flashmat-unet/1";

at::ScalarType scalar_type(WeightsDtype d) {
  switch (d) {
    case WeightsDtype::kF32:
      return at::kFloat;
    case WeightsDtype::kF16:
      return at::kHalf;
    case WeightsDtype::kBF16:
      return at::kBFloat16;
  }
  return at::kFloat;
}

[[noreturn]] void bad(const std::string& origin, const std::string& what) {
  throw Error(ErrorCode::kBadWeights, origin + ": " + what);
}

}  // namespace

const at::Tensor* WeightsFile::find(const std::string& name) const {
  for (const auto& [n, t] : tensors) {
    if (n == name) return &t;
  }
  return nullptr;
}

std::string encode_safetensors(const NamedTensors& tensors,
                               const std::map<std::string, std::string>& metadata,
                               WeightsDtype storage) {
  nlohmann::json header = nlohmann::json::object();
  if (!metadata.empty()) header["__metadata__"] = metadata;
  std::vector<at::Tensor> data;
  std::set<std::string> seen;
  uint64_t offset = 0;
  for (const auto& [name, tensor] : tensors) {
    if (name.empty() || name == "__metadata__" || !seen.insert(name).second) {
      throw Error(ErrorCode::kInvalidArgument, "tensor name '" + name +
                                                   "' is empty, reserved "
                                                   "or repeated");
    }
    auto t = tensor.detach().to(at::kCPU).to(scalar_type(storage)).contiguous();
    const uint64_t bytes = t.numel() * t.element_size();
    header[name] = {{"dtype", weights_dtype_name(storage)},
                    {"shape", t.sizes().vec()},
                    {"data_offsets", {offset, offset + bytes}}};
    offset += bytes;
    data.push_back(t);
  }
  std::string json = header.dump();
  json.append((8 - json.size() % 8) % 8, ' ');  // keeps the data 8-byte aligned
  std::string out(8, '\0');
  const uint64_t n = json.size();
  std::memcpy(out.data(), &n, 8);
  out += json;
  out.reserve(out.size() + offset);
  for (const auto& t : data) {
    out.append(static_cast<const char*>(t.data_ptr()), t.numel() * t.element_size());
  }
  return out;
}

WeightsFile decode_safetensors(const std::string& bytes, const std::string& origin) {
  SafetensorsLayout layout = parse_safetensors_layout(bytes, origin);
  WeightsFile file;
  file.metadata = std::move(layout.metadata);
  if (!layout.entries.empty()) file.storage = layout.entries.front().dtype;
  const char* data = bytes.data() + layout.data_offset;
  for (const auto& e : layout.entries) {
    auto raw = at::empty(e.shape, at::TensorOptions(scalar_type(e.dtype)));
    if (e.end > e.begin) std::memcpy(raw.data_ptr(), data + e.begin, e.end - e.begin);
    file.tensors.emplace_back(e.name, raw.to(at::kFloat));
  }
  return file;
}

void write_safetensors(const std::string& path, const NamedTensors& tensors,
                       const std::map<std::string, std::string>& metadata, WeightsDtype storage) {
  write_file_atomic(path, encode_safetensors(tensors, metadata, storage));
}

WeightsFile read_safetensors(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(ErrorCode::kIoError, "cannot open weights file " + path);
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) throw Error(ErrorCode::kIoError, "cannot read weights file " + path);
  return decode_safetensors(buffer.str(), path);
}

NamedTensors module_tensors(const torch::nn::Module& module) {
  NamedTensors out;
  for (const auto& item : module.named_parameters(/*recurse=*/true)) {
    out.emplace_back(item.key(), item.value().detach().to(at::kCPU, at::kFloat).clone());
  }
  for (const auto& item : module.named_buffers(/*recurse=*/true)) {
    out.emplace_back(item.key(), item.value().detach().to(at::kCPU, at::kFloat).clone());
  }
  return out;
}

void load_module_tensors(torch::nn::Module& module, const WeightsFile& file,
                         const std::string& origin) {
  std::map<std::string, at::Tensor> targets;
  for (const auto& item : module.named_parameters(true)) targets[item.key()] = item.value();
  for (const auto& item : module.named_buffers(true)) targets[item.key()] = item.value();
  for (const auto& [name, t] : file.tensors) {
    if (!targets.count(name)) bad(origin, "unexpected tensor '" + name + "' (not in the model)");
  }
  for (const auto& [name, target] : targets) {
    const at::Tensor* src = file.find(name);
    if (!src)
      bad(origin,
          "missing tensor '" + name + "', expected shape " + shape_text(target.sizes().vec()));
    if (src->sizes() != target.sizes()) {
      bad(origin, "tensor '" + name + "': expected shape " + shape_text(target.sizes().vec()) +
                      ", got " + shape_text(src->sizes().vec()));
    }
  }
  torch::NoGradGuard no_grad;
  for (auto& [name, target] : targets) target.copy_(*file.find(name));
}

void save_model(const std::string& path, UNet& net, const ModelInfo& info, WeightsDtype storage) {
  std::map<std::string, std::string> meta = info.extra;
  meta["format"] = kFormat;
  meta["architecture"] = network_config_to_json(net->config());
  meta["input_transform"] = kInputTransformDescription;
  meta["training_steps"] = std::to_string(info.training_steps);
  if (info.steps_before > 0) meta["training_steps_before"] = std::to_string(info.steps_before);
  meta["generator_version"] = info.generator_version;
  meta["evaluation"] = info.evaluation;
  meta["description"] = info.description;
  meta["storage_dtype"] = weights_dtype_name(storage);
  write_safetensors(path, module_tensors(*net), meta, storage);
}

ModelInfo model_info(const WeightsFile& file, const std::string& origin) {
  auto get = [&](const std::string& key) -> std::string {
    auto it = file.metadata.find(key);
    if (it == file.metadata.end()) bad(origin, "metadata has no '" + key + "'");
    return it->second;
  };
  if (get("format") != kFormat) bad(origin, "format '" + get("format") + "', expected " + kFormat);
  auto transform = file.metadata.find("input_transform");
  if (transform != file.metadata.end() && transform->second != kInputTransformDescription) {
    bad(origin, "input transform '" + transform->second + "' differs from this build's '" +
                    kInputTransformDescription + "'");
  }
  ModelInfo parsed;
  try {
    parsed.config = network_config_from_json(get("architecture"));
  } catch (const Error& e) {
    bad(origin, e.what());
  }
  auto count = [&](const char* key) -> int64_t {
    auto it = file.metadata.find(key);
    if (it == file.metadata.end() || it->second.empty()) return 0;
    try {
      size_t used = 0;
      const long long n = std::stoll(it->second, &used);
      if (used == it->second.size() && n >= 0) return n;
    } catch (const std::exception&) {
    }
    bad(origin, std::string(key) + " '" + it->second + "' is not a non-negative integer");
  };
  parsed.training_steps = count("training_steps");
  parsed.steps_before = count("training_steps_before");
  for (const auto& [k, v] : file.metadata) {
    if (k == "generator_version")
      parsed.generator_version = v;
    else if (k == "evaluation")
      parsed.evaluation = v;
    else if (k == "description")
      parsed.description = v;
    else if (k != "format" && k != "architecture" && k != "input_transform" &&
             k != "training_steps" && k != "training_steps_before" && k != "storage_dtype")
      parsed.extra[k] = v;
  }
  return parsed;
}

UNet model_from_weights(const WeightsFile& file, const std::string& origin, ModelInfo* info) {
  const ModelInfo parsed = model_info(file, origin);
  UNet net(parsed.config);
  load_module_tensors(*net, file, origin);
  net->eval();
  if (info) *info = parsed;
  return net;
}

UNet load_model(const std::string& path, ModelInfo* info) {
  return model_from_weights(read_safetensors(path), path, info);
}

}  // namespace flashmat
