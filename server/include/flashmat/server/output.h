// One stored output of a capture (a map, the prepared input, a preview, the SVBRDF for
// re-rendering): what engines produce and the store keeps. A plain value type, apart from the
// store so that engines do not depend on SQL.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace flashmat::server {

struct Output {
  std::string name;  // "normal.png", ..., "input.png", "render-flash.png", "svbrdf.bin"
  std::string content_type;
  std::string etag;  // strong, quoted
  std::vector<uint8_t> bytes;
};

}  // namespace flashmat::server
