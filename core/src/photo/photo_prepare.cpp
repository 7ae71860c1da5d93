// The upload-to-network-input pipeline: validate options, bound and decode, pick the field of
// view, centre-crop, linearise and area-resize, orient. The crop is cut from the stored image
// and only the small result is oriented, so a 12 MP photo is never rotated or copied whole.
#include <algorithm>
#include <cmath>
#include <string>

#include "flashmat/base/capture_geometry.h"
#include "flashmat/base/error.h"
#include "flashmat/photo/photo.h"
#include "photo_internal.h"

namespace flashmat {

namespace {

void check_fov(double degrees, const char* what) {
  if (!valid_fov_degrees(degrees)) {
    throw Error(ErrorCode::kInvalidArgument,
                std::string(what) + " must be in [" + std::to_string(int(kMinFovDegrees)) + ", " +
                    std::to_string(int(kMaxFovDegrees)) + "] degrees, got " +
                    std::to_string(degrees));
  }
}

void validate(const PhotoOptions& o) {
  if (o.output_size < 16 || o.output_size > 4096) {
    throw Error(ErrorCode::kInvalidArgument,
                "output size must be in [16, 4096], got " + std::to_string(o.output_size));
  }
  check_fov(o.target_fov_degrees, "target field of view");
  if (o.fov_degrees) check_fov(*o.fov_degrees, "field of view");
  if (o.focal_length_35mm) {
    check_fov(fov_from_focal_length_35mm(*o.focal_length_35mm),
              "field of view implied by the focal length");
  }
  if (o.max_pixels <= 0) throw Error(ErrorCode::kInvalidArgument, "max_pixels must be positive");
  if (o.min_crop_pixels < 1) {
    throw Error(ErrorCode::kInvalidArgument, "min_crop_pixels must be at least 1");
  }
}

// Parses, bounds and reads EXIF without decoding pixels; fills format, size (oriented) and
// the EXIF fields of `info`.
photo_detail::Container inspect(const std::vector<uint8_t>& bytes, int64_t max_pixels,
                                PhotoInfo& info) {
  photo_detail::Container container = photo_detail::parse_container(bytes);
  const int64_t pixels = int64_t(container.width) * container.height;
  if (pixels > max_pixels) {
    throw Error(ErrorCode::kImageTooLarge, "image declares " + std::to_string(container.width) +
                                               "x" + std::to_string(container.height) +
                                               " pixels, over the limit of " +
                                               std::to_string(max_pixels));
  }
  photo_detail::ExifInfo exif = photo_detail::read_exif(container.exif);
  // HEIF's own rotation and mirroring are applied while decoding and supersede EXIF's.
  if (container.format == "heif") exif.orientation = 1;
  const cv::Size oriented =
      photo_detail::oriented_size({container.width, container.height}, exif.orientation);
  info.format = container.format;
  info.width = oriented.width;
  info.height = oriented.height;
  info.exif_orientation = exif.orientation;
  info.exif_focal_length_35mm = exif.focal_length_35mm;
  return container;
}

// Largest JPEG decode reduction that leaves at least four times the output resolution in the
// crop: with that margin the sRGB-space shrink stays near 8-bit quantisation (measured mean
// difference ~0.001, max ~0.02 on 12 MP phone photos; a margin of two gave 0.004 and 0.09).
int fast_reduction(const PhotoOptions& o, int side) {
  for (int k : {8, 4, 2}) {
    if (side / k >= 4 * o.output_size) return k;
  }
  return 1;
}

// The camera's field of view and where it came from, in the documented priority order.
std::pair<double, const char*> choose_fov(const PhotoOptions& o, const PhotoInfo& info) {
  if (o.fov_degrees) return {*o.fov_degrees, "fov"};
  if (o.focal_length_35mm) {
    return {fov_from_focal_length_35mm(*o.focal_length_35mm), "focal-length"};
  }
  if (info.exif_focal_length_35mm) {
    const double fov = fov_from_focal_length_35mm(*info.exif_focal_length_35mm);
    if (valid_fov_degrees(fov)) return {fov, "exif"};  // absurd EXIF values are ignored
  }
  return {kDefaultPhoneFovDegrees, "default"};
}

}  // namespace

cv::Mat decode_image(const std::vector<uint8_t>& bytes, int64_t max_pixels, PhotoInfo* info) {
  PhotoInfo local;
  PhotoInfo& filled = info ? *info : local;
  const photo_detail::Container container = inspect(bytes, max_pixels, filled);
  const cv::Mat stored = photo_detail::decode_pixels(bytes, container);
  return photo_detail::apply_orientation(photo_detail::to_float_rgb(stored, false),
                                         filled.exif_orientation);
}

PreparedPhoto prepare_photo(const std::vector<uint8_t>& bytes, const PhotoOptions& options) {
  validate(options);
  PreparedPhoto out;
  PhotoInfo& info = out.info;
  const photo_detail::Container container = inspect(bytes, options.max_pixels, info);

  const auto [fov, source] = choose_fov(options, info);
  info.fov_degrees = fov;
  info.fov_source = source;

  // Pinhole: focal length in pixels from the longer side, then the side the target covers.
  const int longer = std::max(info.width, info.height);
  const int shorter = std::min(info.width, info.height);
  const double focal_px = 0.5 * longer / std::tan(0.5 * fov * kPi / 180.0);
  const double wanted = 2.0 * focal_px * std::tan(0.5 * options.target_fov_degrees * kPi / 180.0);
  int side = static_cast<int>(std::lround(wanted));
  if (side > shorter) {
    side = shorter;
    info.crop_clamped = true;
  }
  info.crop_side = side;
  if (side < options.min_crop_pixels) {
    throw Error(ErrorCode::kImageTooSmall, "the crop covering the training field of view is " +
                                               std::to_string(side) +
                                               " pixels wide, under the minimum of " +
                                               std::to_string(options.min_crop_pixels));
  }

  // Centred in the oriented image, then mapped back to stored pixels.
  const cv::Rect crop((info.width - side) / 2, (info.height - side) / 2, side, side);
  const cv::Rect stored_crop =
      photo_detail::stored_rect(crop, cv::Size(info.width, info.height), info.exif_orientation);
  const int reduction =
      options.fast_decode && container.format == "jpeg" ? fast_reduction(options, side) : 1;
  const cv::Mat stored = photo_detail::decode_pixels(bytes, container, reduction);
  // libjpeg's reduced pixel j covers full pixels [j k, (j + 1) k): the same square in reduced
  // pixels has fractional bounds, which the area filter honours.
  const double k = reduction;
  const cv::Rect2d reduced_crop(stored_crop.x / k, stored_crop.y / k, stored_crop.width / k,
                                stored_crop.height / k);
  // Linearised before the area average, so it averages light, not sRGB codes. A square box
  // filter commutes with flips and transposes, so orienting the small result is exact.
  const cv::Mat linear = photo_detail::to_float_rgb_resized(
      stored, reduced_crop, !options.input_is_linear, options.output_size);
  out.linear = photo_detail::apply_orientation(linear, info.exif_orientation);
  return out;
}

}  // namespace flashmat
