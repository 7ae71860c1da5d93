// Private to core/src/export: the stored maps decoded and converted once to the
// metallic-roughness form every export writes (glb, MaterialX, engine presets); export.h
// states the metalness rule. Pure functions, thread-safe.
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <string>
#include <vector>

#include "flashmat/export.h"

namespace flashmat::export_detail {

constexpr double kDielectricF0 = 0.04;  // glTF's and MaterialX's dielectric F0 at IOR 1.5

struct MetalRough {
  cv::Mat base_srgb8;       // CV_8UC3 RGB: mix(diffuse, F0, metalness), sRGB-encoded
  cv::Mat metalness8;       // CV_8UC1 linear
  cv::Mat roughness8;       // CV_8UC1 linear, as stored (alpha = r^2)
  cv::Mat normal8;          // CV_8UC3 RGB (n + 1) / 2, OpenGL, as stored
  cv::Mat f0;               // CV_32FC3 linear specular F0 as stored
  double max_dielectric_f0 = 0;  // largest F0 channel over texels with metalness < 0.5
};

// Decodes the four stored PNGs (kCorruptImage when one does not decode or the sizes differ).
MetalRough metal_rough(const MapPngs& maps);

// A PNG with one more chunk (`type`: 4 letters) right after IHDR.
std::vector<uint8_t> with_chunk(const std::vector<uint8_t>& png, const char type[4],
                                const std::string& data);
// Colour-space tags a reader honours: sRGB (the sRGB chunk, with gAMA 1/2.2 for readers that
// only know gAMA) or linear (gAMA 1.0), so tools need no guessing.
std::vector<uint8_t> tag_srgb(const std::vector<uint8_t>& png);
std::vector<uint8_t> tag_linear(const std::vector<uint8_t>& png);

// 8-bit RGB or grey (CV_8UC3 RGB / CV_8UC1 / CV_8UC4 RGBA) as PNG.
std::vector<uint8_t> encode_png(const cv::Mat& image);
uint8_t to_srgb8(double linear);

}  // namespace flashmat::export_detail
