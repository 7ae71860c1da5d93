#include "flashmat/capture/capture.h"

namespace flashmat::capture {

PhotoOptions photo_options(const proto::CaptureParams& params, int64_t max_pixels) {
  PhotoOptions o;
  o.output_size = params.resolution;
  o.input_is_linear = params.linear;
  o.fov_degrees = params.fov_degrees;
  o.focal_length_35mm = params.focal_length_35mm;
  o.max_pixels = max_pixels;
  // Maps above the network's side take their detail from the photo: the crop must hold that
  // many pixels rather than be enlarged to them.
  if (params.resolution > proto::kResolutionStep) o.min_crop_pixels = params.resolution;
  return o;
}

proto::PhotoSummary summarize(const PhotoInfo& info) {
  proto::PhotoSummary s;
  s.format = info.format;
  s.width = info.width;
  s.height = info.height;
  s.exif_orientation = info.exif_orientation;
  s.fov_degrees = info.fov_degrees;
  s.fov_source = info.fov_source;
  s.crop_side = info.crop_side;
  s.crop_clamped = info.crop_clamped;
  return s;
}

proto::RefinementReport summarize(const RefineReport& report, int budget) {
  proto::RefinementReport r;
  r.budget = budget;
  r.renders = report.renders;
  r.questioned = report.renders > 0;
  r.dielectric = report.dielectric;
  if (r.questioned) {
    r.finish_roughness = report.finish_roughness;
    r.network_score = report.network_score;
    r.dielectric_score = report.dielectric_score;
  }
  r.exposure = report.exposure;
  r.photo_error_before = report.photo_error_before;
  r.photo_error_after = report.photo_error_after;
  r.clipped_share = report.masked_share;
  r.network_specular = report.network_specular;
  r.network_hole = report.network_hole;
  r.milliseconds = report.milliseconds;
  return r;
}

}  // namespace flashmat::capture
