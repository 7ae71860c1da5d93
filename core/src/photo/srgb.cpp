// Transfer functions and the field-of-view helper: small pure functions shared by the
// photo pipeline and its callers.
#include <algorithm>
#include <cmath>

#include "flashmat/base/capture_geometry.h"
#include "flashmat/base/error.h"
#include "flashmat/photo/photo.h"

namespace flashmat {

namespace {}  // namespace

float srgb_to_linear(float v) {
  // Clamp first so NaN and out-of-range values cannot leak through the power.
  const float c = std::isnan(v) ? 0.0f : std::clamp(v, 0.0f, 1.0f);
  return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
}

float linear_to_srgb(float v) {
  const float c = std::isnan(v) ? 0.0f : std::clamp(v, 0.0f, 1.0f);
  return c <= 0.0031308f ? c * 12.92f : 1.055f * std::pow(c, 1.0f / 2.4f) - 0.055f;
}

double fov_from_focal_length_35mm(double focal_mm) {
  if (!(focal_mm > 0) || !std::isfinite(focal_mm)) {
    throw Error(ErrorCode::kInvalidArgument,
                "35 mm-equivalent focal length must be positive, got " + std::to_string(focal_mm));
  }
  // Longer side of the 36x24 mm frame: half-width 18 mm.
  return 2.0 * std::atan(18.0 / focal_mm) * 180.0 / kPi;
}

}  // namespace flashmat
