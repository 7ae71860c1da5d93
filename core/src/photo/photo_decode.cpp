// Pixel decoding (JPEG through libjpeg, PNG through libpng, HEIF through libheif, the rest
// through OpenCV) and the EXIF orientation,
// behind the container checks.
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "flashmat/base/error.h"
#include "flashmat/photo/photo.h"
#include "photo_internal.h"

namespace flashmat::photo_detail {

cv::Mat decode_pixels(const std::vector<uint8_t>& bytes, const Container& container,
                      int reduction) {
  // Always three channels (grey expanded, alpha dropped), 16-bit kept, orientation left to us
  // so it is applied exactly once whatever OpenCV's defaults.
  int flags = cv::IMREAD_COLOR | cv::IMREAD_ANYDEPTH | cv::IMREAD_IGNORE_ORIENTATION;
  if (container.format != "jpeg") reduction = 1;  // OpenCV would decode, then resize
  switch (reduction) {
    case 2: flags = cv::IMREAD_REDUCED_COLOR_2 | cv::IMREAD_IGNORE_ORIENTATION; break;
    case 4: flags = cv::IMREAD_REDUCED_COLOR_4 | cv::IMREAD_IGNORE_ORIENTATION; break;
    case 8: flags = cv::IMREAD_REDUCED_COLOR_8 | cv::IMREAD_IGNORE_ORIENTATION; break;
    default: reduction = 1; break;
  }
  cv::Mat image;
  if (container.format == "jpeg") image = decode_jpeg_pixels(bytes, reduction);
  if (container.format == "png") image = decode_png_pixels(bytes);
  if (container.format == "heif") image = decode_heif_pixels(bytes);
  try {
    if (image.empty()) image = cv::imdecode(bytes, flags);
  } catch (const cv::Exception& e) {
    throw Error(ErrorCode::kCorruptImage,
                container.format + " image failed to decode: " + e.what());
  }
  if (image.empty()) {
    throw Error(ErrorCode::kCorruptImage, container.format + " image failed to decode");
  }
  if (image.cols != (container.width + reduction - 1) / reduction ||
      image.rows != (container.height + reduction - 1) / reduction) {
    throw Error(ErrorCode::kCorruptImage,
                container.format + " image decoded to a size other than its header's");
  }
  if (image.channels() != 3 || (image.depth() != CV_8U && image.depth() != CV_16U)) {
    throw Error(ErrorCode::kCorruptImage,
                container.format + " image has an unsupported pixel format");
  }
  return image;
}

cv::Mat apply_orientation(const cv::Mat& image, int orientation) {
  cv::Mat out;
  switch (orientation) {
    case 2: cv::flip(image, out, 1); break;   // mirrored horizontally
    case 3: cv::flip(image, out, -1); break;  // rotated 180
    case 4: cv::flip(image, out, 0); break;   // mirrored vertically
    case 5: cv::transpose(image, out); break;
    case 6:  // stored rotated: turn 90 degrees clockwise to display
      cv::rotate(image, out, cv::ROTATE_90_CLOCKWISE);
      break;
    case 7:
      cv::transpose(image, out);
      cv::flip(out, out, -1);
      break;
    case 8: cv::rotate(image, out, cv::ROTATE_90_COUNTERCLOCKWISE); break;
    default: out = image; break;
  }
  return out;
}

}  // namespace flashmat::photo_detail
