// SVBRDF maps as plain float planes, torch-free: the stored form the service re-renders from
// (svbrdf.bin), PNG encodings of the maps and renders (through core's photo/png_encode.h), and
// a Lambertian stand-in renderer for the fake engines. The real engine converts flashmat::Svbrdf tensors to and from MapPlanes.
//
// Plane order (all in [0,1]): normal x, y, z as (n + 1) / 2; diffuse r, g, b; roughness;
// specular r, g, b. Row 0 is the top of the image.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "flashmat/server/engine.h"

namespace flashmat::server {

struct MapPlanes {
  static constexpr int kChannels = 10;
  int width = 0, height = 0;
  std::vector<float> data;  // [kChannels][height][width]

  MapPlanes() = default;
  MapPlanes(int w, int h) : width(w), height(h), data(size_t(kChannels) * w * h, 0.f) {}
  float* plane(int c) { return data.data() + size_t(c) * width * height; }
  const float* plane(int c) const { return data.data() + size_t(c) * width * height; }
};

// svbrdf.bin: "FMSV", version 1, width, height (uint32 little-endian), then the planes as
// uint16 (value * 65535). Decoding throws std::runtime_error on a malformed blob.
std::vector<uint8_t> encode_svbrdf_blob(const MapPlanes& maps);
MapPlanes decode_svbrdf_blob(const std::vector<uint8_t>& blob);

// 8-bit PNG of one map ("normal", "diffuse", "roughness" (grey), "specular") in the core's
// exported-map convention (flashmat/maps/map_io.h): diffuse and specular sRGB-encoded, normal as
// (n + 1) / 2 (OpenGL) and roughness linear.
std::vector<uint8_t> encode_map_planes_png(const MapPlanes& maps, const std::string& map);
// 8-bit sRGB PNG of a linear RGB image (CV_32FC3, RGB order), clipped to [0,1].
std::vector<uint8_t> encode_linear_rgb_png(const cv::Mat& rgb_linear);

// Every map made to wrap around without a seam (flashmat/export/relief.h): the capture parameter
// `tileable`. Normals are renormalised.
void make_planes_tileable(MapPlanes& maps);
// `copies` x `copies` copies of the maps side by side: what the "tiled" preview renders.
MapPlanes tile_planes(const MapPlanes& maps, int copies);
// The maps at half their side (2 x 2 averages; normals renormalised; odd sides drop the last
// row or column).
MapPlanes halve_planes(const MapPlanes& maps);
// What a preview renders when it is not the stored maps themselves (std::nullopt): for
// "tiled" 2 x 2 copies of them, halved first when the maps are wider than kMaxTiledCopySide.
constexpr int kMaxTiledCopySide = 1024;
std::optional<MapPlanes> preview_planes(const MapPlanes& stored, const std::string& preview);

// Renders `maps` under `scene` to an sRGB PNG: each engine's own renderer. `stored` says the
// maps are the capture's stored maps (the same object on every such call, so a renderer may
// convert them once), not maps made for this one preview.
using PreviewRenderer = std::function<std::vector<uint8_t>(
    const MapPlanes& maps, bool stored, const RenderRequest& scene)>;

// Every output of a capture from its maps, in the engines' one order: the four map PNGs,
// input.png (given), each preview, svbrdf.bin. Previews are rendered from the stored (16-bit)
// maps, not the float ones: render.png re-renders the stored maps, and under the flash it must
// reproduce renders/flash.png exactly.
std::vector<Output> capture_outputs(const MapPlanes& maps, std::vector<uint8_t> input_png,
                                    const PreviewRenderer& render_png);

// A stand-in renderer for the fake engines: Lambertian only (diffuse (1 - s) / pi, n.l, 1/d^2)
// under the request's point light. The real engine renders with flashmat::render (full GGX);
// the microfacet terms are deliberately not re-implemented here. Returns linear RGB, CV_32FC3.
cv::Mat render_lambert_planes(const MapPlanes& maps, const RenderRequest& request);

}  // namespace flashmat::server
