// Photo preparation: turns the bytes a phone uploads (JPEG or PNG) into the network's input, a
// linear RGB square covering the 50 degree training field of view. Torch-free, so the server
// can validate uploads without touching the network.
//
// Steps: sniff and bound the header (pixel limit checked before the full decode), decode,
// apply the EXIF orientation, find the camera's field of view (EXIF 35 mm-equivalent focal
// length, else the caller's override, else kDefaultPhoneFovDegrees), centre-crop the square
// that covers the training field of view, undo the sRGB curve, area-resize to the output size.
// Every failure is a flashmat::Error with a code from error.h.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "flashmat/base/capture_geometry.h"  // kTrainingFovDegrees

namespace flashmat {

// Horizontal-equivalent field of view assumed for a phone's main camera when EXIF says
// nothing: a 26 mm (35 mm-equivalent) lens, whose diagonal field of view is ~79.5 degrees; we
// use the field of view across the image's longer side, ~69.4 degrees.
constexpr double kDefaultPhoneFovDegrees = 69.4;
// Declared width x height above this is refused before decoding (every default below uses it).
constexpr int64_t kDefaultMaxPixels = 50'000'000;

struct PhotoOptions {
  int output_size = 256;                      // side of the prepared square
  bool input_is_linear = false;               // skip the sRGB decode (already linear data)
  std::optional<double> fov_degrees;          // camera field of view across the longer side
  std::optional<double> focal_length_35mm;    // overrides EXIF; converted to a field of view
  double target_fov_degrees = kTrainingFovDegrees;
  int64_t max_pixels = kDefaultMaxPixels;     // declared width*height above this is refused
  int min_crop_pixels = 64;                   // crop side below this is refused (too small)
  // JPEG only: let libjpeg shrink 2, 4 or 8 times while decoding, keeping at least four times
  // the output resolution in the crop. About 4x faster on 12 MP photos; the first shrink
  // averages sRGB codes rather than light (differences ~0.001 mean, ~0.02 max in linear).
  bool fast_decode = false;
};

struct PhotoInfo {
  std::string format;          // "jpeg" or "png"
  int width = 0, height = 0;   // decoded size after orientation
  int exif_orientation = 1;    // 1..8, 1 when absent
  double fov_degrees = 0;      // field of view used for the crop (longer side)
  std::string fov_source;      // "exif", "focal-length", "fov", or "default"
  int crop_side = 0;           // side of the square crop in source pixels
  // The camera's field of view is narrower than the target: the whole shorter side was used,
  // so the prepared square covers less than target_fov_degrees.
  bool crop_clamped = false;
  std::optional<double> exif_focal_length_35mm;  // as found in EXIF, whether used or not
};

struct PreparedPhoto {
  cv::Mat linear;  // output_size x output_size, CV_32FC3, RGB order, linear values in [0,1]
  PhotoInfo info;
};

// Format and declared size from the header, after a walk over the JPEG markers or PNG chunks
// (under a millisecond for a 12 MP photo; no pixel is decoded). Throws kEmptyInput,
// kNotAnImage, or kCorruptImage for an unreadable header or a truncated file.
struct ImageHeader {
  std::string format;  // "jpeg" or "png"
  int width = 0, height = 0;  // as stored, before EXIF orientation
};
ImageHeader read_image_header(const std::vector<uint8_t>& bytes);

// Full-resolution decode with the EXIF orientation applied: CV_32FC3, RGB, values in [0,1] as
// stored (sRGB-encoded for ordinary photos). Refuses width*height > max_pixels before decoding.
// Fills format, width, height, exif_orientation and exif_focal_length_35mm of `info` if given.
cv::Mat decode_image(const std::vector<uint8_t>& bytes, int64_t max_pixels = kDefaultMaxPixels,
                     PhotoInfo* info = nullptr);

// Decodes and prepares; throws flashmat::Error on any bad input.
PreparedPhoto prepare_photo(const std::vector<uint8_t>& bytes, const PhotoOptions& options = {});

// Field of view across the longer side for a 35 mm-equivalent focal length (36x24 mm frame).
double fov_from_focal_length_35mm(double focal_mm);

// sRGB transfer functions on values in [0,1].
float srgb_to_linear(float v);
float linear_to_srgb(float v);

}  // namespace flashmat
