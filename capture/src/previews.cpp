// The shared render scenes; see previews.h.
#include "flashmat/capture/previews.h"

#include "flashmat/base/capture_geometry.h"

namespace flashmat::capture {

double light_intensity(const RenderRequest& r) {
  return r.intensity >= 0 ? r.intensity : centre_lit_intensity(r.light[0], r.light[1], r.light[2]);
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

}  // namespace flashmat::capture
