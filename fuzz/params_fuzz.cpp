// Any query string as capture parameters: parse_capture_params either throws flashmat::Error
// or returns parameters that survive a round trip through capture_param_fields.
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "flashmat/base/error.h"
#include "flashmat/proto/api.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  // "name=value&name=value..." (no percent-decoding: the HTTP layer has done it).
  const std::string text(reinterpret_cast<const char*>(data), size);
  std::vector<std::pair<std::string, std::string>> fields;
  size_t start = 0;
  while (start <= text.size()) {
    size_t end = text.find('&', start);
    if (end == std::string::npos) end = text.size();
    const std::string part = text.substr(start, end - start);
    const size_t eq = part.find('=');
    fields.emplace_back(part.substr(0, eq), eq == std::string::npos ? "" : part.substr(eq + 1));
    start = end + 1;
  }
  try {
    flashmat::proto::CaptureParams p = flashmat::proto::parse_capture_params(fields, 4096);
    flashmat::proto::CaptureParams q =
        flashmat::proto::parse_capture_params(flashmat::proto::capture_param_fields(p), 4096);
    if (!(p == q)) __builtin_trap();
  } catch (const flashmat::Error&) {
  }
  return 0;
}
