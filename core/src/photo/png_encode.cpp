// Float images to PNG; see png_encode.h.
#include "flashmat/photo/png_encode.h"

#include <algorithm>
#include <cmath>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "flashmat/base/error.h"
#include "flashmat/photo/photo.h"  // linear_to_srgb

namespace flashmat {
namespace {

template <typename T>
void quantise_rows(const FloatImage& im, bool srgb, float scale, cv::Mat& out) {
  // One pass over the texels, rows in parallel: no full-size temporaries at 2048 px.
  cv::parallel_for_(cv::Range(0, im.height), [&](const cv::Range& rows) {
    for (int y = rows.start; y < rows.end; ++y) {
      T* dst = out.ptr<T>(y);
      for (int c = 0; c < im.channels; ++c) {
        const float* src =
            im.data + c * im.channel_stride + int64_t(y) * im.width * im.pixel_stride;
        const int slot = im.channels == 3 ? 2 - c : c;  // OpenCV wants BGR
        for (int x = 0; x < im.width; ++x) {
          const float raw = src[int64_t(x) * im.pixel_stride];
          float v = std::isnan(raw) ? 0.0f : std::clamp(raw, 0.0f, 1.0f);
          if (srgb) v = linear_to_srgb(v);
          dst[x * im.channels + slot] = static_cast<T>(std::lrint(v * scale));
        }
      }
    }
  });
}

}  // namespace

cv::Mat quantise_image(const FloatImage& im, bool srgb, int bit_depth) {
  if (!im.data || (im.channels != 1 && im.channels != 3) || im.height < 1 || im.width < 1) {
    throw Error(ErrorCode::kInvalidArgument, "images are 1 or 3 channels of at least 1x1 pixels");
  }
  if (bit_depth != 8 && bit_depth != 16) {
    throw Error(ErrorCode::kInvalidArgument,
                "bit depth must be 8 or 16, got " + std::to_string(bit_depth));
  }
  cv::Mat out(im.height, im.width, CV_MAKETYPE(bit_depth == 8 ? CV_8U : CV_16U, im.channels));
  if (bit_depth == 8)
    quantise_rows<uint8_t>(im, srgb, 255.0f, out);
  else
    quantise_rows<uint16_t>(im, srgb, 65535.0f, out);
  return out;
}

std::vector<uint8_t> encode_float_png(const FloatImage& image, bool srgb, int bit_depth) {
  const cv::Mat pixels = quantise_image(image, srgb, bit_depth);
  std::vector<uint8_t> bytes;
  try {
    if (cv::imencode(".png", pixels, bytes)) return bytes;
  } catch (const cv::Exception& e) {
    throw Error(ErrorCode::kIoError, std::string("PNG encoding failed: ") + e.what());
  }
  throw Error(ErrorCode::kIoError, "PNG encoding failed");
}

}  // namespace flashmat
