// Any bytes as a weights file: the layout parser either throws flashmat::Error or returns
// entries that exactly tile the data with sizes matching their shapes and dtypes.
#include <cstdint>
#include <string>

#include "flashmat/base/error.h"
#include "flashmat/model/safetensors.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string bytes(reinterpret_cast<const char*>(data), size);
  try {
    flashmat::SafetensorsLayout layout = flashmat::parse_safetensors_layout(bytes);
    uint64_t cursor = 0;
    for (const auto& e : layout.entries) {
      uint64_t numel = 1;
      for (int64_t d : e.shape) numel *= uint64_t(d);
      if (e.begin != cursor || e.end - e.begin != numel * flashmat::weights_dtype_bytes(e.dtype))
        __builtin_trap();
      cursor = e.end;
    }
    if (layout.data_offset + cursor != bytes.size()) __builtin_trap();
  } catch (const flashmat::Error&) {
  }
  return 0;
}
