// capture.json (api.h): one description of a capture's files for every writer.
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <string>

#include "flashmat/base/capture_geometry.h"
#include "flashmat/proto/api.h"

namespace flashmat::proto {

std::string format_time(int64_t ms) {
  std::time_t secs = static_cast<std::time_t>(ms / 1000);
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char buf[80];
  std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec,
                static_cast<int>(ms % 1000));
  return buf;
}

nlohmann::json capture_json(const CaptureResource& capture,
                            const std::optional<std::array<double, 2>>& height_range) {
  char input[160];
  std::snprintf(input, sizeof input,
                "the network's input: the photo cropped to the %g degree training field of view "
                "and resized, sRGB-encoded for display",
                kTrainingFovDegrees);
  nlohmann::json j = capture;
  j["maps"] = {
      {"normal.png",
       "tangent-space unit normal as (n + 1) / 2, +z out of the plane, +y up (OpenGL), 8-bit RGB"},
      {"diffuse.png", "diffuse albedo, sRGB-encoded (as glTF expects), 8-bit RGB"},
      {"roughness.png", "GGX roughness r (alpha = r^2), linear, 8-bit grey"},
      {"specular.png", "specular albedo (Fresnel F0), sRGB-encoded, 8-bit RGB"},
      {"height.png",
       "height integrated from the normals (Frankot-Chellappa), 16-bit grey over "
       "height_range_plane_units (0 = lowest); the plane is 2 units wide"},
      {"ao.png", "ambient occlusion from that height, linear, 8-bit grey (1 = open)"},
      {"input.png", input}};
  j["brdf"] =
      "Cook-Torrance with GGX distribution, Schlick-GGX masking and Schlick Fresnel "
      "(Deschaintre et al. 2018)";
  j["plane"] = "the material plane spans [-1,1]^2; row 0 is +y";
  if (height_range) {
    // To the 9 significant digits height.png records, so a range read back from the PNG
    // (`flashmat download`) and one taken from the integration agree.
    nlohmann::json range = nlohmann::json::array();
    for (double v : *height_range) {
      char text[32];
      std::snprintf(text, sizeof text, "%.9g", v);
      range.push_back(std::strtod(text, nullptr));
    }
    j["height_range_plane_units"] = range;
  }
  return j;
}

std::optional<std::array<double, 2>> height_range_of_png(const std::string& png) {
  static const std::string key = std::string("tEXtflashmat:height-range") + '\0';
  const size_t at = png.find(key);
  if (at == std::string::npos || at < 4) return std::nullopt;
  const unsigned char* len = reinterpret_cast<const unsigned char*>(png.data() + at - 4);
  const size_t length = size_t(len[0]) << 24 | size_t(len[1]) << 16 | size_t(len[2]) << 8 | len[3];
  const size_t text_at = at + key.size();
  const size_t text_end = at + 4 + length;  // the chunk's data ends here
  if (length < key.size() - 4 || text_end > png.size()) return std::nullopt;
  const std::string text = png.substr(text_at, text_end - text_at);
  double lo = 0, hi = 0;
  char rest = 0;
  if (std::sscanf(text.c_str(), "%lf %lf%c", &lo, &hi, &rest) != 2) return std::nullopt;
  return std::array<double, 2>{lo, hi};
}

}  // namespace flashmat::proto
