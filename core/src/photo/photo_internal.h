// Private to the photo module: container parsing, pixel decoding and EXIF reading, split so
// each step can be read (and fail) on its own.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

namespace flashmat::photo_detail {

// What a walk over the container's markers or chunks finds, without decoding pixels.
struct Container {
  std::string format;  // "jpeg", "png" or "heif"
  int width = 0, height = 0;
  // The EXIF block as libexif wants it: "Exif\0\0" followed by the TIFF structure; empty if none.
  std::vector<uint8_t> exif;
};

// Throws kEmptyInput, kNotAnImage or kCorruptImage (truncated: no EOI / IEND, bad lengths,
// zero dimensions). Cost is one pass over the bytes, independent of the declared size.
Container parse_container(const std::vector<uint8_t>& bytes);

// Decodes the pixels of an already parsed container: BGR, CV_8UC3 or CV_16UC3, as stored
// (no orientation). Throws kCorruptImage when the decoder fails or disagrees with the header.
// reduction 2, 4 or 8 (JPEG only) lets libjpeg shrink while decoding: ceil(w / reduction).
cv::Mat decode_pixels(const std::vector<uint8_t>& bytes, const Container& container,
                      int reduction = 1);

// JPEG only, through libjpeg (reduction 1, 2, 4 or 8). Throws kCorruptImage when libjpeg
// fails or the data ends before the declared frame (libjpeg would only warn and pad the
// missing rows); returns an empty Mat for CMYK / YCCK, which OpenCV converts instead.
cv::Mat decode_jpeg_pixels(const std::vector<uint8_t>& bytes, int reduction);
// PNG through libpng: CV_8UC3 or CV_16UC3, BGR, as cv::imdecode would give, with libpng's
// warnings dropped instead of printed. Throws kCorruptImage with libpng's error message.
cv::Mat decode_png_pixels(const std::vector<uint8_t>& bytes);

// HEIF / HEIC through libheif (heif_decode.cpp): an ISO-media file libheif can read; its
// primary image's displayed size and EXIF block (no pixels decoded); its pixels, BGR, CV_8UC3
// or CV_16UC3 (10/12-bit scaled to 16), rotation and mirroring applied. kCorruptImage on
// failure.
bool looks_like_heif(const std::vector<uint8_t>& bytes);
Container parse_heif(const std::vector<uint8_t>& bytes);
cv::Mat decode_heif_pixels(const std::vector<uint8_t>& bytes);

struct ExifInfo {
  int orientation = 1;  // 1..8
  std::optional<double> focal_length_35mm;
};

// Never throws for bad EXIF: unreadable or out-of-range tags are ignored.
ExifInfo read_exif(const std::vector<uint8_t>& exif_block);

// Rotates / flips an image stored with EXIF orientation `orientation` into display order.
cv::Mat apply_orientation(const cv::Mat& image, int orientation);
// Size of the image once oriented (width and height swap for orientations 5..8).
cv::Size oriented_size(cv::Size stored, int orientation);
// The stored-image rectangle that becomes `rect` of the oriented image, so a crop can be
// taken before orienting: orienting the crop equals cropping the oriented image.
cv::Rect stored_rect(const cv::Rect& rect, cv::Size oriented, int orientation);

// BGR 8- or 16-bit -> RGB float in [0,1], optionally through the sRGB decode.
cv::Mat to_float_rgb(const cv::Mat& bgr, bool decode_srgb);
// The same conversion of the square `crop` of `bgr`, fused with an area resize to size x size
// (exactly cv::INTER_AREA's box weights when shrinking): one pass, no full-size float copy.
// The crop may have fractional bounds when shrinking; partly covered pixels count partly.
cv::Mat to_float_rgb_resized(const cv::Mat& bgr, const cv::Rect2d& crop, bool decode_srgb,
                             int size);

}  // namespace flashmat::photo_detail
