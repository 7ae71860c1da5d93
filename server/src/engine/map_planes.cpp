#include "engine/map_planes.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include "flashmat/base/capture_geometry.h"
#include "flashmat/export/relief.h"
#include "flashmat/photo/png_encode.h"

namespace flashmat::server {
namespace {

constexpr char kMagic[4] = {'F', 'M', 'S', 'V'};
constexpr uint32_t kVersion = 1;
constexpr size_t kHeader = 16;

void put_u32(std::vector<uint8_t>& out, uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<uint8_t>(v >> (8 * i)));
}

uint32_t get_u32(const uint8_t* p) {
  return uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24;
}

}  // namespace

std::vector<uint8_t> encode_svbrdf_blob(const MapPlanes& maps) {
  std::vector<uint8_t> out(kMagic, kMagic + 4);
  put_u32(out, kVersion);
  put_u32(out, static_cast<uint32_t>(maps.width));
  put_u32(out, static_cast<uint32_t>(maps.height));
  out.resize(kHeader + maps.data.size() * 2);
  uint8_t* p = out.data() + kHeader;
  for (float v : maps.data) {
    const auto q = static_cast<uint16_t>(std::lround(std::clamp(v, 0.f, 1.f) * 65535.f));
    *p++ = static_cast<uint8_t>(q & 0xff);
    *p++ = static_cast<uint8_t>(q >> 8);
  }
  return out;
}

MapPlanes decode_svbrdf_blob(const std::vector<uint8_t>& blob) {
  if (blob.size() < kHeader || std::memcmp(blob.data(), kMagic, 4) != 0 ||
      get_u32(blob.data() + 4) != kVersion)
    throw std::runtime_error("not an SVBRDF blob");
  uint32_t w = get_u32(blob.data() + 8), h = get_u32(blob.data() + 12);
  if (w == 0 || h == 0 || w > 16384 || h > 16384 ||
      blob.size() != kHeader + size_t(MapPlanes::kChannels) * w * h * 2)
    throw std::runtime_error("SVBRDF blob has the wrong size");
  MapPlanes maps(static_cast<int>(w), static_cast<int>(h));
  const uint8_t* p = blob.data() + kHeader;
  for (size_t i = 0; i < maps.data.size(); ++i, p += 2)
    maps.data[i] = float(uint16_t(p[0] | p[1] << 8)) / 65535.f;
  return maps;
}

std::vector<uint8_t> encode_map_planes_png(const MapPlanes& maps, const std::string& map) {
  int first = 0, channels = 3;
  if (map == "normal")
    first = 0;
  else if (map == "diffuse")
    first = 3;
  else if (map == "roughness")
    first = 6, channels = 1;
  else if (map == "specular")
    first = 7;
  else
    throw std::invalid_argument("unknown map " + map);
  const bool srgb = map == "diffuse" || map == "specular";
  return encode_float_png(FloatImage::planar(maps.plane(first), channels, maps.height, maps.width),
                          srgb);
}

std::vector<uint8_t> encode_linear_rgb_png(const cv::Mat& rgb_linear) {
  if (rgb_linear.type() != CV_32FC3) throw std::invalid_argument("renders are CV_32FC3");
  const cv::Mat pixels = rgb_linear.isContinuous() ? rgb_linear : rgb_linear.clone();
  return encode_float_png(
      FloatImage::interleaved(pixels.ptr<float>(), 3, pixels.rows, pixels.cols), true);
}

cv::Mat render_lambert_planes(const MapPlanes& maps, const RenderRequest& request) {
  double intensity =
      light_intensity(request);
  cv::Mat out(maps.height, maps.width, CV_32FC3);
  for (int y = 0; y < maps.height; ++y) {
    auto* row = out.ptr<cv::Vec3f>(y);
    float py = 1.f - (2.f * y + 1.f) / maps.height;
    for (int x = 0; x < maps.width; ++x) {
      size_t i = size_t(y) * maps.width + x;
      float px = -1.f + (2.f * x + 1.f) / maps.width;
      float lx = float(request.light[0]) - px, ly = float(request.light[1]) - py,
            lz = float(request.light[2]);
      float d2 = lx * lx + ly * ly + lz * lz;
      float inv = 1.f / std::sqrt(d2);
      float nx = maps.plane(0)[i] * 2 - 1, ny = maps.plane(1)[i] * 2 - 1,
            nz = maps.plane(2)[i] * 2 - 1;
      float nlen = std::sqrt(nx * nx + ny * ny + nz * nz) + 1e-8f;
      float cos_l = std::max(0.f, (nx * lx + ny * ly + nz * lz) * inv / nlen);
      for (int c = 0; c < 3; ++c) {
        float diffuse = maps.plane(3 + c)[i] * (1.f - maps.plane(7 + c)[i]) / float(kPi);
        row[x][c] = float(diffuse * cos_l * intensity / d2);
      }
    }
  }
  return out;
}

void make_planes_tileable(MapPlanes& maps) {
  flashmat::make_svbrdf_planes_tileable(maps.data.data(), maps.width, maps.height);
}

MapPlanes tile_planes(const MapPlanes& maps, int copies) {
  MapPlanes out(maps.width * copies, maps.height * copies);
  for (int c = 0; c < MapPlanes::kChannels; ++c) {
    const float* src = maps.plane(c);
    float* dst = out.plane(c);
    for (int y = 0; y < out.height; ++y)
      for (int x = 0; x < out.width; ++x)
        dst[size_t(y) * out.width + x] = src[size_t(y % maps.height) * maps.width + x % maps.width];
  }
  return out;
}

MapPlanes halve_planes(const MapPlanes& maps) {
  MapPlanes out(maps.width / 2, maps.height / 2);
  for (int c = 0; c < MapPlanes::kChannels; ++c) {
    const float* src = maps.plane(c);
    float* dst = out.plane(c);
    for (int y = 0; y < out.height; ++y)
      for (int x = 0; x < out.width; ++x) {
        const size_t i = size_t(2 * y) * maps.width + 2 * x;
        dst[size_t(y) * out.width + x] =
            0.25f * (src[i] + src[i + 1] + src[i + maps.width] + src[i + maps.width + 1]);
      }
  }
  // Averaged normals are shorter than unit: renormalise in [-1, 1].
  float *nx = out.plane(0), *ny = out.plane(1), *nz = out.plane(2);
  for (size_t i = 0; i < size_t(out.width) * out.height; ++i) {
    const float x = 2 * nx[i] - 1, y = 2 * ny[i] - 1, z = 2 * nz[i] - 1;
    const float n = std::max(1e-6f, std::sqrt(x * x + y * y + z * z));
    nx[i] = 0.5f * (x / n + 1);
    ny[i] = 0.5f * (y / n + 1);
    nz[i] = 0.5f * (z / n + 1);
  }
  return out;
}

std::optional<MapPlanes> preview_planes(const MapPlanes& stored, const std::string& preview) {
  if (preview != "tiled") return std::nullopt;
  // Four copies of a large capture would render at twice its side: the copies are halved
  // first, so no preview is larger than the maps.
  return tile_planes(stored.width > kMaxTiledCopySide ? halve_planes(stored) : stored, 2);
}

std::vector<Output> capture_outputs(const MapPlanes& maps, std::vector<uint8_t> input_png,
                                    const PreviewRenderer& render_png) {
  std::vector<Output> outputs;
  for (const auto& m : proto::map_names())
    outputs.push_back(make_output(map_output(m), "image/png", encode_map_planes_png(maps, m)));
  outputs.push_back(make_output(kInputOutput, "image/png", std::move(input_png)));
  std::vector<uint8_t> blob = encode_svbrdf_blob(maps);
  const MapPlanes stored = decode_svbrdf_blob(blob);
  for (const auto& p : proto::preview_names()) {
    const std::optional<MapPlanes> own = preview_planes(stored, p);
    outputs.push_back(make_output(preview_output(p), "image/png",
                                  render_png(own ? *own : stored, !own, preview_render(p))));
  }
  outputs.push_back(make_output(kSvbrdfOutput, "application/octet-stream", std::move(blob)));
  return outputs;
}

}  // namespace flashmat::server
