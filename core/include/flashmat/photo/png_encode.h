// Float images to 8- or 16-bit pixels and PNG, torch-free: the one encoder behind core's map
// and image files (maps/map_io.h), the server's stored-map PNGs and its stand-in renders.
//
// Contract: values are clamped to [0,1] (NaN written as 0), optionally sRGB-encoded, and
// rounded to the nearest level; 1 or 3 channels (RGB order in, PNG's RGB order out). Errors
// are flashmat::Error: kInvalidArgument for a bad shape or bit depth, kIoError when the codec
// fails. Thread-safe; rows are converted in parallel (OpenCV's thread pool).
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

namespace flashmat {

// A view of float pixels: value (c, y, x) at data[c * channel_stride + (y * width + x) *
// pixel_stride]. Planar [C,H,W]: channel_stride = H * W, pixel_stride = 1; interleaved
// [H,W,C]: channel_stride = 1, pixel_stride = C.
struct FloatImage {
  const float* data = nullptr;
  int channels = 0, height = 0, width = 0;
  int64_t channel_stride = 0, pixel_stride = 1;

  static FloatImage planar(const float* data, int channels, int height, int width) {
    return {data, channels, height, width, int64_t(height) * width, 1};
  }
  static FloatImage interleaved(const float* data, int channels, int height, int width) {
    return {data, channels, height, width, 1, channels};
  }
};

// The pixels as an OpenCV image of CV_8U or CV_16U (BGR for colour, as OpenCV's codecs want).
cv::Mat quantise_image(const FloatImage& image, bool srgb, int bit_depth);

// PNG bytes of the image.
std::vector<uint8_t> encode_float_png(const FloatImage& image, bool srgb, int bit_depth = 8);

}  // namespace flashmat
