// Private to core/src/export: the stored maps decoded and converted once to the
// metallic-roughness form every export writes (glb, MaterialX, engine presets); export.h
// states the metalness rule. Pure functions, thread-safe.
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <string>
#include <vector>

#include "flashmat/export/export.h"

namespace flashmat::export_detail {

constexpr double kDielectricF0 = 0.04;  // glTF's and MaterialX's dielectric F0 at IOR 1.5

// The four maps as floats in [0, 1]: normal (n + 1) / 2 and roughness as stored, diffuse and
// specular linear; CV_32FC3 RGB (roughness CV_32FC1), all one size.
struct MapImages {
  cv::Mat normal, diffuse, roughness, specular;
};
// From the stored PNGs (8- or 16-bit; kCorruptImage when one does not decode or the sizes
// differ) or from full-precision planes (kInvalidArgument for a wrong plane count).
MapImages decode_maps(const MapPngs& maps);
MapImages maps_from_floats(const MapFloats& maps);

struct MetalRough {
  cv::Mat base;       // CV_32FC3 linear: mix(diffuse, F0, metalness)
  cv::Mat metalness;  // CV_32FC1
  cv::Mat roughness;  // CV_32FC1, as stored (alpha = r^2)
  cv::Mat normal;     // CV_32FC3 (n + 1) / 2, OpenGL, as stored
  cv::Mat f0;         // CV_32FC3 linear specular F0, as stored
  double max_dielectric_f0 = 0;  // largest F0 channel over texels with metalness < 0.5
};
MetalRough metal_rough(const MapImages& maps);

// A float image in [0, 1] (clipped) as 8- or 16-bit integers, sRGB-encoded or linear.
cv::Mat quantize(const cv::Mat& image, int bits, bool srgb);

// A PNG with one more chunk (`type`: 4 letters) right after IHDR.
std::vector<uint8_t> with_chunk(const std::vector<uint8_t>& png, const char type[4],
                                const std::string& data);
// Colour-space tags a reader honours: sRGB (the sRGB chunk, with gAMA 1/2.2 for readers that
// only know gAMA) or linear (gAMA 1.0), so tools need no guessing.
std::vector<uint8_t> tag_srgb(const std::vector<uint8_t>& png);
std::vector<uint8_t> tag_linear(const std::vector<uint8_t>& png);

// 8- or 16-bit RGB or grey (RGB / grey / RGBA channel order) as PNG.
std::vector<uint8_t> encode_png(const cv::Mat& image);

}  // namespace flashmat::export_detail
