// The metallic-roughness conversion shared by every export; see export.h for the rule.
#include "metal_rough.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

#include "flashmat/base/error.h"
#include "flashmat/photo/photo.h"  // srgb_to_linear, linear_to_srgb

namespace flashmat {
namespace {

double smoothstep(double e0, double e1, double x) {
  double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

double luminance(const float c[3]) { return 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]; }

// A stored map PNG as float RGB in [0, 1] (grey maps expanded), or kCorruptImage.
cv::Mat decode_rgb(const std::vector<uint8_t>& png, const char* name) {
  cv::Mat m = png.empty() ? cv::Mat() : cv::imdecode(png, cv::IMREAD_ANYDEPTH | cv::IMREAD_COLOR);
  if (m.empty()) throw Error(ErrorCode::kCorruptImage, std::string(name) + " map does not decode");
  cv::cvtColor(m, m, cv::COLOR_BGR2RGB);
  cv::Mat f;
  m.convertTo(f, CV_32F, m.depth() == CV_16U ? 1.0 / 65535 : 1.0 / 255);
  return f;
}

cv::Mat srgb_decoded(const cv::Mat& encoded) {
  cv::Mat out = encoded.clone();
  for (auto it = out.begin<cv::Vec3f>(); it != out.end<cv::Vec3f>(); ++it)
    for (int c = 0; c < 3; ++c) (*it)[c] = srgb_to_linear((*it)[c]);
  return out;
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

cv::Mat quantize(const cv::Mat& image, int bits, bool srgb) {
  if (bits != 8 && bits != 16) throw Error(ErrorCode::kInvalidArgument, "PNG maps are 8 or 16 bits");
  const double top = bits == 8 ? 255 : 65535;
  cv::Mat out(image.size(), CV_MAKETYPE(bits == 8 ? CV_8U : CV_16U, image.channels()));
  const int n = image.rows * image.cols * image.channels();
  const float* src = image.ptr<float>();
  for (int i = 0; i < n; ++i) {
    double v = std::clamp(double(src[i]), 0.0, 1.0);
    if (srgb) v = std::clamp(double(linear_to_srgb(float(v))), 0.0, 1.0);
    const long q = std::lround(v * top);
    if (bits == 8)
      out.ptr<uint8_t>()[i] = uint8_t(q);
    else
      out.ptr<uint16_t>()[i] = uint16_t(q);
  }
  return out;
}

std::vector<uint8_t> encode_png(const cv::Mat& image) {
  cv::Mat out = image;
  if (image.channels() == 3) cv::cvtColor(image, out, cv::COLOR_RGB2BGR);
  if (image.channels() == 4) cv::cvtColor(image, out, cv::COLOR_RGBA2BGRA);
  std::vector<uint8_t> bytes;
  if (!cv::imencode(".png", out, bytes)) throw std::runtime_error("PNG encoding failed");
  return bytes;
}

MapImages decode_maps(const MapPngs& maps) {
  MapImages m;
  m.normal = decode_rgb(maps.normal, "normal");
  m.diffuse = srgb_decoded(decode_rgb(maps.diffuse, "diffuse"));
  cv::Mat rough_rgb = decode_rgb(maps.roughness, "roughness");
  cv::extractChannel(rough_rgb, m.roughness, 0);
  m.specular = srgb_decoded(decode_rgb(maps.specular, "specular"));
  for (const cv::Mat* x : {&m.diffuse, &m.roughness, &m.specular})
    if (x->size() != m.normal.size()) throw Error(ErrorCode::kCorruptImage, "the maps differ in size");
  return m;
}

MapImages maps_from_floats(const MapFloats& maps) {
  const size_t n = size_t(maps.width) * size_t(maps.height);
  if (maps.width < 1 || maps.height < 1 || maps.planes.size() != 10 * n)
    throw Error(ErrorCode::kInvalidArgument, "full-precision maps need 10 planes of width x height");
  auto image = [&](int first, int count) {
    std::vector<cv::Mat> planes;
    for (int c = 0; c < count; ++c)
      planes.push_back(cv::Mat(maps.height, maps.width, CV_32F,
                               const_cast<float*>(maps.planes.data()) + (first + c) * n));
    cv::Mat merged;
    cv::merge(planes, merged);  // a copy: the result does not borrow `maps`
    return merged;
  };
  return {image(0, 3), image(3, 3), image(6, 1), image(7, 3)};
}

MetalRough metal_rough(const MapImages& maps) {
  MetalRough r;
  const int h = maps.normal.rows, w = maps.normal.cols;
  r.normal = maps.normal;
  r.roughness = maps.roughness;
  r.f0 = maps.specular;
  r.base.create(h, w, CV_32FC3);
  r.metalness.create(h, w, CV_32FC1);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const cv::Vec3f d = maps.diffuse.at<cv::Vec3f>(y, x), s = maps.specular.at<cv::Vec3f>(y, x);
      const double m = metalness(&s[0], &d[0]);
      cv::Vec3f& b = r.base.at<cv::Vec3f>(y, x);
      for (int c = 0; c < 3; ++c) {
        b[c] = float((1 - m) * d[c] + m * s[c]);
        if (m < 0.5) r.max_dielectric_f0 = std::max(r.max_dielectric_f0, double(s[c]));
      }
      r.metalness.at<float>(y, x) = float(m);
    }
  return r;
}

}  // namespace export_detail
}  // namespace flashmat
