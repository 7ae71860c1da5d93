// Sample conversion and resampling: code values to linear floats through a lookup table, and a
// fused linearise + area resize so a 12 MP photo never becomes a 90 MB float image.
#include <algorithm>
#include <array>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "flashmat/photo/photo.h"
#include "photo_internal.h"

namespace flashmat::photo_detail {

namespace {

// Code value -> float for 8- or 16-bit samples, optionally through the sRGB decode. Built once;
// function-local statics are thread-safe to initialise.
const std::vector<float>& lookup_table(bool sixteen_bit, bool decode_srgb) {
  auto build = [](int levels, bool srgb) {
    std::vector<float> table(levels);
    for (int i = 0; i < levels; ++i) {
      const float v = static_cast<float>(i) / static_cast<float>(levels - 1);
      table[i] = srgb ? srgb_to_linear(v) : v;
    }
    return table;
  };
  static const std::array<std::vector<float>, 4> tables = {build(256, false), build(256, true),
                                                           build(65536, false), build(65536, true)};
  return tables[(sixteen_bit ? 2 : 0) + (decode_srgb ? 1 : 0)];
}

// Converts row y of `bgr` into `rgb` (3 floats per pixel).
template <typename Pixel>
void convert_row(const cv::Mat& bgr, int y, const std::vector<float>& table, float* rgb) {
  const Pixel* src = bgr.ptr<Pixel>(y);
  for (int x = 0; x < bgr.cols; ++x) {
    rgb[3 * x + 0] = table[src[x][2]];
    rgb[3 * x + 1] = table[src[x][1]];
    rgb[3 * x + 2] = table[src[x][0]];
  }
}

void convert_row(const cv::Mat& bgr, int y, const std::vector<float>& table, float* rgb) {
  if (bgr.depth() == CV_16U) {
    convert_row<cv::Vec3w>(bgr, y, table, rgb);
  } else {
    convert_row<cv::Vec3b>(bgr, y, table, rgb);
  }
}

// Box-filter taps for shrinking the span [start, start + length) of an axis to m samples
// (length >= m). Input pixel `first + k` adds w0 to output `out` and w1 to out + 1: with a
// scale >= 1 a pixel straddles at most one boundary; the span's end pixels may be partial.
struct Tap {
  int out;
  float w0, w1;
};

struct Taps {
  int first = 0;  // first input pixel touched
  std::vector<Tap> taps;
};

Taps area_taps(double start, double length, int m) {
  const double scale = length / m, end = start + length;
  Taps result;
  result.first = static_cast<int>(std::floor(start));
  const int last = static_cast<int>(std::ceil(end));  // exclusive
  for (int i = result.first; i < last; ++i) {
    const double lo = std::max<double>(i, start), hi = std::min<double>(i + 1, end);
    const int out = std::clamp(static_cast<int>(std::floor((lo - start) / scale)), 0, m - 1);
    const double boundary = start + (out + 1) * scale;
    if (out + 1 < m && hi > boundary + 1e-9) {
      result.taps.push_back({out, float(boundary - lo), float(hi - boundary)});
    } else {
      result.taps.push_back({out, float(std::max(0.0, hi - lo)), 0.0f});
    }
  }
  return result;
}

}  // namespace

cv::Mat to_float_rgb(const cv::Mat& bgr, bool decode_srgb) {
  const std::vector<float>& table = lookup_table(bgr.depth() == CV_16U, decode_srgb);
  cv::Mat out(bgr.rows, bgr.cols, CV_32FC3);
  for (int y = 0; y < bgr.rows; ++y) convert_row(bgr, y, table, out.ptr<float>(y));
  return out;
}

cv::Mat to_float_rgb_resized(const cv::Mat& bgr, const cv::Rect2d& crop, bool decode_srgb,
                             int size) {
  if (crop.width < size) {  // enlarging: small, so convert then let OpenCV interpolate
    const cv::Rect whole(cvRound(crop.x), cvRound(crop.y), cvRound(crop.width),
                         cvRound(crop.height));
    cv::Mat out;
    cv::resize(to_float_rgb(bgr(whole), decode_srgb), out, cv::Size(size, size), 0, 0,
               cv::INTER_AREA);
    return out;
  }
  const std::vector<float>& table = lookup_table(bgr.depth() == CV_16U, decode_srgb);
  const Taps columns = area_taps(crop.x, crop.width, size);
  const Taps rows = area_taps(crop.y, crop.height, size);
  const int x0 = columns.first, width = static_cast<int>(columns.taps.size());
  std::vector<float> row(3 * width), shrunk(3 * size);
  cv::Mat out(size, size, CV_32FC3, cv::Scalar::all(0));
  for (size_t r = 0; r < rows.taps.size(); ++r) {
    convert_row(bgr(cv::Rect(x0, rows.first + static_cast<int>(r), width, 1)), 0, table,
                row.data());
    std::fill(shrunk.begin(), shrunk.end(), 0.0f);
    for (int x = 0; x < width; ++x) {
      const Tap t = columns.taps[x];
      for (int c = 0; c < 3; ++c) {
        shrunk[3 * t.out + c] += t.w0 * row[3 * x + c];
        if (t.w1 > 0) shrunk[3 * (t.out + 1) + c] += t.w1 * row[3 * x + c];
      }
    }
    const Tap t = rows.taps[r];
    float* dst0 = out.ptr<float>(t.out);
    float* dst1 = t.w1 > 0 ? out.ptr<float>(t.out + 1) : nullptr;
    for (int i = 0; i < 3 * size; ++i) {
      dst0[i] += t.w0 * shrunk[i];
      if (dst1) dst1[i] += t.w1 * shrunk[i];
    }
  }
  out *= 1.0 / ((crop.width / size) * (crop.height / size));
  return out;
}

cv::Size oriented_size(cv::Size stored, int orientation) {
  return orientation >= 5 && orientation <= 8 ? cv::Size(stored.height, stored.width) : stored;
}

cv::Rect stored_rect(const cv::Rect& r, cv::Size oriented, int orientation) {
  const int w = oriented.width, h = oriented.height;
  const int right = w - r.x - r.width, bottom = h - r.y - r.height;  // margins
  switch (orientation) {
    case 2: return {right, r.y, r.width, r.height};
    case 3: return {right, bottom, r.width, r.height};
    case 4: return {r.x, bottom, r.width, r.height};
    case 5: return {r.y, r.x, r.height, r.width};
    case 6: return {r.y, right, r.height, r.width};
    case 7: return {bottom, right, r.height, r.width};
    case 8: return {bottom, r.x, r.height, r.width};
    default: return r;
  }
}

}  // namespace flashmat::photo_detail
