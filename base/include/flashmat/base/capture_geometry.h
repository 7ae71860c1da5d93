// The capture scene's geometry, without torch: the material plane spans [-1, 1]^2 at z = 0 and
// the camera looks straight down at it from the distance where the plane fills its field of
// view. The renderer (FlashGeometry) and the torch-free service both place their cameras here.
#pragma once

#include <algorithm>
#include <cmath>

namespace flashmat {

constexpr double kPi = 3.14159265358979323846;

// The field of view the network was trained on: every photo is cropped to it (photo.h), and
// the capture scene's camera sees the plane through it.
constexpr double kTrainingFovDegrees = 50.0;

// The fields of view a capture accepts, in degrees, bounds included: the API's parameter, the
// photo preparation (and its EXIF fallback) and the tools' --fov flags all check this range.
constexpr double kMinFovDegrees = 1.0;
constexpr double kMaxFovDegrees = 179.0;
inline bool valid_fov_degrees(double degrees) {
  return degrees >= kMinFovDegrees && degrees <= kMaxFovDegrees;  // false for NaN
}

// How far a phone's flash sits from its lens, at most, in plane units (the plane is 2 wide):
// the synthetic photos draw their flash within it, the refinement looks for it within it.
constexpr double kMaxFlashOffset = 0.3;

// Camera height over the plane for a full field of view across the square crop: 1 / tan(fov/2),
// ~2.1445 for the 50 degree training field of view.
inline double camera_distance_for_fov(double fov_degrees) {
  return 1.0 / std::tan(fov_degrees * kPi / 360.0);
}

// Radiant intensity under which a white Lambertian texel at the plane centre, lit by a point
// light at (x, y, z) in plane units, renders 1.0: pi d^2 / cos(theta), the cosine floored at
// 0.2 so that raking lights stay visible. For the capture flash (straight above, at the camera
// distance d) it is pi d^2, the renderer's default flash (FlashGeometry::flash_intensity).
inline double centre_lit_intensity(double x, double y, double z) {
  const double d2 = x * x + y * y + z * z;
  const double cos_theta = std::max(0.2, z / std::sqrt(std::max(d2, 1e-12)));
  return kPi * d2 / cos_theta;
}

}  // namespace flashmat
