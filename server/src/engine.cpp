#include "flashmat/server/engine.h"

#include <algorithm>
#include <cmath>

#include "flashmat/capture_geometry.h"
#include "flashmat/server/crypto.h"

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


RenderRequest flash_render() {
  const double d = camera_distance_for_fov(kTrainingFovDegrees);
  return {{0, 0, d}, {0, 0, d}, -1};
}

RenderRequest preview_render(const std::string& preview) {
  RenderRequest r = flash_render();
  if (preview == "raking")
    r.light = {-3.0, 0.0, 0.8};
  else if (preview == "top")
    r.light = {0.0, 2.0, 2.0};
  return r;
}

double render_default_intensity(const std::array<double, 3>& light) {
  double d2 = light[0] * light[0] + light[1] * light[1] + light[2] * light[2];
  double cos_theta = std::max(0.2, light[2] / std::sqrt(std::max(d2, 1e-12)));
  return kPi * d2 / cos_theta;
}

}  // namespace flashmat::server
