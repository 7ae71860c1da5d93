// The metallic-roughness conversion shared by every export; see export.h for the rule.
#include "metal_rough.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "flashmat/error.h"
#include "flashmat/photo.h"  // srgb_to_linear, linear_to_srgb

namespace flashmat {
namespace {

double smoothstep(double e0, double e1, double x) {
  double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

double luminance(const float c[3]) { return 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]; }

// A stored map PNG as 8-bit RGB (grey maps expanded), or kCorruptImage.
cv::Mat decode_rgb8(const std::vector<uint8_t>& png, const char* name) {
  cv::Mat m = png.empty() ? cv::Mat() : cv::imdecode(png, cv::IMREAD_COLOR);
  if (m.empty()) throw Error(ErrorCode::kCorruptImage, std::string(name) + " map does not decode");
  if (m.depth() != CV_8U) m.convertTo(m, CV_8U, 1.0 / 257);
  cv::cvtColor(m, m, cv::COLOR_BGR2RGB);
  return m;
}

}  // namespace

double metalness(const float specular[3], const float diffuse[3]) {
  const double s = luminance(specular), d = luminance(diffuse);
  return smoothstep(0.12, 0.3, s) * smoothstep(0.5, 0.8, s / std::max(s + d, 1e-6));
}

namespace export_detail {

namespace {

uint32_t crc32(const uint8_t* data, size_t n) {
  uint32_t crc = ~0u;
  for (size_t i = 0; i < n; ++i) {
    crc ^= data[i];
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
  }
  return ~crc;
}

void put_be32(std::vector<uint8_t>& out, uint32_t v) {
  for (int i = 3; i >= 0; --i) out.push_back(uint8_t(v >> (8 * i)));
}

std::string be32(uint32_t v) {
  std::string s;
  for (int i = 3; i >= 0; --i) s.push_back(char(uint8_t(v >> (8 * i))));
  return s;
}

}  // namespace

std::vector<uint8_t> with_chunk(const std::vector<uint8_t>& png, const char type[4],
                                const std::string& data) {
  constexpr size_t kAfterIhdr = 8 + 25;  // signature, then IHDR (length, type, 13, CRC)
  if (png.size() < kAfterIhdr) throw std::runtime_error("not a PNG from imencode");
  std::vector<uint8_t> chunk;
  put_be32(chunk, uint32_t(data.size()));
  chunk.insert(chunk.end(), type, type + 4);
  chunk.insert(chunk.end(), data.begin(), data.end());
  put_be32(chunk, crc32(chunk.data() + 4, chunk.size() - 4));
  std::vector<uint8_t> out(png.size() + chunk.size());
  std::copy(png.data(), png.data() + kAfterIhdr, out.data());
  std::copy(chunk.data(), chunk.data() + chunk.size(), out.data() + kAfterIhdr);
  std::copy(png.data() + kAfterIhdr, png.data() + png.size(), out.data() + kAfterIhdr + chunk.size());
  return out;
}

std::vector<uint8_t> tag_srgb(const std::vector<uint8_t>& png) {
  // Both right after IHDR: before IDAT, as the format requires.
  return with_chunk(with_chunk(png, "gAMA", be32(45455)), "sRGB", std::string(1, '\0'));
}

std::vector<uint8_t> tag_linear(const std::vector<uint8_t>& png) {
  return with_chunk(png, "gAMA", be32(100000));
}

uint8_t to_srgb8(double linear) {
  const float encoded = linear_to_srgb(float(std::clamp(linear, 0.0, 1.0)));
  return uint8_t(std::lround(std::clamp(double(encoded), 0.0, 1.0) * 255));
}

std::vector<uint8_t> encode_png(const cv::Mat& image) {
  cv::Mat out = image;
  if (image.channels() == 3) cv::cvtColor(image, out, cv::COLOR_RGB2BGR);
  if (image.channels() == 4) cv::cvtColor(image, out, cv::COLOR_RGBA2BGRA);
  std::vector<uint8_t> bytes;
  if (!cv::imencode(".png", out, bytes)) throw std::runtime_error("PNG encoding failed");
  return bytes;
}

MetalRough metal_rough(const MapPngs& maps) {
  MetalRough r;
  r.normal8 = decode_rgb8(maps.normal, "normal");
  const cv::Mat diffuse = decode_rgb8(maps.diffuse, "diffuse");
  const cv::Mat roughness = decode_rgb8(maps.roughness, "roughness");
  const cv::Mat specular = decode_rgb8(maps.specular, "specular");
  for (const cv::Mat* m : {&diffuse, &roughness, &specular})
    if (m->size() != r.normal8.size())
      throw Error(ErrorCode::kCorruptImage, "the maps differ in size");
  const int h = r.normal8.rows, w = r.normal8.cols;
  r.base_srgb8.create(h, w, CV_8UC3);
  r.metalness8.create(h, w, CV_8UC1);
  r.roughness8.create(h, w, CV_8UC1);
  r.f0.create(h, w, CV_32FC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      float d[3], s[3];
      for (int c = 0; c < 3; ++c) {
        d[c] = srgb_to_linear(diffuse.at<cv::Vec3b>(y, x)[c] / 255.f);
        s[c] = srgb_to_linear(specular.at<cv::Vec3b>(y, x)[c] / 255.f);
      }
      const double m = metalness(s, d);
      cv::Vec3b& b = r.base_srgb8.at<cv::Vec3b>(y, x);
      for (int c = 0; c < 3; ++c) b[c] = to_srgb8((1 - m) * d[c] + m * s[c]);
      r.metalness8.at<uint8_t>(y, x) = uint8_t(std::lround(m * 255));
      r.roughness8.at<uint8_t>(y, x) = roughness.at<cv::Vec3b>(y, x)[0];
      cv::Vec3f& f = r.f0.at<cv::Vec3f>(y, x);
      for (int c = 0; c < 3; ++c) {
        f[c] = s[c];
        if (m < 0.5) r.max_dielectric_f0 = std::max(r.max_dielectric_f0, double(s[c]));
      }
    }
  return r;
}

}  // namespace export_detail
}  // namespace flashmat
