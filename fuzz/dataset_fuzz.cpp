// Any bytes as a sample of the paper's dataset format (one PNG of five square tiles): the
// reader either throws flashmat::Error or returns five maps of one side with values in range
// and unit normals. Under a 1 MP limit, so one input stays fast.
#include <ATen/ATen.h>
#include <ATen/Parallel.h>

#include <cstdint>
#include <vector>

#include "flashmat/base/error.h"
#include "flashmat/maps/map_io.h"

namespace {

bool in_unit_range(const at::Tensor& t) {
  return t.min().item<float>() >= 0.f && t.max().item<float>() <= 1.f;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const bool once = [] {
    at::set_num_threads(1);
    return true;
  }();
  (void)once;
  const std::vector<uint8_t> bytes(data, data + size);
  flashmat::DatasetOptions options;
  options.max_pixels = 1'000'000;
  try {
    flashmat::DatasetSample s = flashmat::decode_dataset_sample(bytes, options);
    const int64_t side = s.input.size(2);
    for (const at::Tensor* t : {&s.input, &s.maps.normal, &s.maps.diffuse, &s.maps.roughness,
                                &s.maps.specular}) {
      if (t->dim() != 4 || t->size(0) != 1 || t->size(2) != side || t->size(3) != side)
        __builtin_trap();
    }
    if (!in_unit_range(s.input) || !in_unit_range(s.maps.diffuse) ||
        !in_unit_range(s.maps.roughness) || !in_unit_range(s.maps.specular))
      __builtin_trap();
    const at::Tensor length = s.maps.normal.norm(2, 1);
    if ((length - 1).abs().max().item<float>() > 1e-3f) __builtin_trap();
  } catch (const flashmat::Error&) {
  }
  return 0;
}
