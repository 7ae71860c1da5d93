#include "flashmat/server/engine.h"

#include "crypto.h"

namespace flashmat::server {

std::string map_output(const std::string& map) { return map + ".png"; }
std::string preview_output(const std::string& preview) { return "render-" + preview + ".png"; }

Output make_output(const std::string& name, const std::string& content_type,
                   std::vector<uint8_t> bytes) {
  Output o;
  o.name = name;
  o.content_type = content_type;
  o.etag = "\"" + sha256_hex(bytes).substr(0, 32) + "\"";
  o.bytes = std::move(bytes);
  return o;
}

proto::PhotoSummary check_photo(const std::vector<uint8_t>& photo,
                                const proto::CaptureParams& params, int64_t max_pixels) {
  PhotoOptions o = capture::photo_options(params, max_pixels);
  o.fast_decode = true;
  return capture::summarize(prepare_photo(photo, o).info);
}

}  // namespace flashmat::server
