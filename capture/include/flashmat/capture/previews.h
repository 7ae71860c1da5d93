// The render scenes every engine shares: the capture's own flash and the fixed previews, as
// point lights and cameras over the material plane (plane units: it spans [-1, 1]^2). The
// torch engine renders them with core's renderer, the fake engines with a stand-in; both take
// the scene from here. Torch-free.
//
// Contract: pure functions, thread-safe.
#pragma once

#include <array>
#include <string>

namespace flashmat::capture {

// A point light and a point camera over the material plane.
struct RenderRequest {
  std::array<double, 3> light{0, 0, 0};
  std::array<double, 3> view{0, 0, 0};
  double intensity = -1;  // < 0: light_intensity() decides
};

// The request's intensity: its own, or centre_lit_intensity (base/capture_geometry.h) of its
// light.
double light_intensity(const RenderRequest& request);

// The capture's own flash: co-located with the camera, at the height where the 50 degree
// training field of view just covers the plane.
RenderRequest flash_render();
// Fixed previews (proto::preview_names()): "flash" (the capture's flash), "raking" (a low light
// from the left, about 15 degrees above the plane, shows relief), "top" (light from the top
// edge at 45 degrees), "tiled" (the flash over 2 x 2 copies of the maps: seams show). Any other
// name is the flash.
RenderRequest preview_render(const std::string& preview);

}  // namespace flashmat::capture
