// PNG map sets for MaterialX, Unreal, Unity and Blender; see export.h for names and packing.
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <string>

#include "flashmat/base/error.h"
#include "flashmat/export/export.h"
#include "flashmat/export/relief.h"
#include "metal_rough.h"

namespace flashmat {
namespace {

using namespace export_detail;

std::string safe_name(const std::string& name) {
  std::string out;
  for (char c : name)
    out += (std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-') ? c : '_';
  return out.empty() ? "flashmat" : out;
}

// DirectX normals: green (the tangent-space y) flipped, on encoded (n + 1) / 2 floats.
cv::Mat flip_green(const cv::Mat& normal) {
  cv::Mat out = normal.clone();
  for (auto it = out.begin<cv::Vec3f>(); it != out.end<cv::Vec3f>(); ++it) (*it)[1] = 1.f - (*it)[1];
  return out;
}

std::string mtlx_document(const std::string& n, double specular_weight) {
  auto image = [](const std::string& node, const char* type, const std::string& file,
                  const char* colorspace) {
    std::string attr = colorspace ? std::string(" colorspace=\"") + colorspace + "\"" : "";
    return "    <image name=\"" + node + "\" type=\"" + type + "\">\n"
           "      <input name=\"file\" type=\"filename\" value=\"" + file + "\"" + attr + " />\n"
           "    </image>\n";
  };
  const std::string ng = "NG_" + n;
  char weight[32];
  std::snprintf(weight, sizeof weight, "%.6g", specular_weight);
  return "<?xml version=\"1.0\"?>\n"
         "<!-- flashmat capture " + n + ": a MaterialX standard_surface (see flashmat/export/export.h) -->\n"
         "<materialx version=\"1.38\" colorspace=\"lin_rec709\">\n"
         "  <nodegraph name=\"" + ng + "\">\n" +
         image("base_color_image", "color3", "base_color.png", "srgb_texture") +
         image("metalness_image", "float", "metalness.png", nullptr) +
         image("roughness_image", "float", "roughness.png", nullptr) +
         image("specular_color_image", "color3", "specular_color.png", "srgb_texture") +
         image("normal_image", "vector3", "normal.png", nullptr) +
         "    <normalmap name=\"normal_map\" type=\"vector3\">\n"
         "      <input name=\"in\" type=\"vector3\" nodename=\"normal_image\" />\n"
         "    </normalmap>\n"
         "    <output name=\"base_color_out\" type=\"color3\" nodename=\"base_color_image\" />\n"
         "    <output name=\"metalness_out\" type=\"float\" nodename=\"metalness_image\" />\n"
         "    <output name=\"roughness_out\" type=\"float\" nodename=\"roughness_image\" />\n"
         "    <output name=\"specular_color_out\" type=\"color3\" nodename=\"specular_color_image\" />\n"
         "    <output name=\"normal_out\" type=\"vector3\" nodename=\"normal_map\" />\n"
         "  </nodegraph>\n"
         "  <standard_surface name=\"SR_" + n + "\" type=\"surfaceshader\">\n"
         "    <input name=\"base\" type=\"float\" value=\"1\" />\n"
         "    <input name=\"base_color\" type=\"color3\" nodegraph=\"" + ng + "\" output=\"base_color_out\" />\n"
         "    <input name=\"metalness\" type=\"float\" nodegraph=\"" + ng + "\" output=\"metalness_out\" />\n"
         "    <input name=\"specular\" type=\"float\" value=\"" + weight + "\" />\n"
         "    <input name=\"specular_color\" type=\"color3\" nodegraph=\"" + ng + "\" output=\"specular_color_out\" />\n"
         "    <input name=\"specular_roughness\" type=\"float\" nodegraph=\"" + ng + "\" output=\"roughness_out\" />\n"
         "    <input name=\"specular_IOR\" type=\"float\" value=\"1.5\" />\n"
         "    <input name=\"normal\" type=\"vector3\" nodegraph=\"" + ng + "\" output=\"normal_out\" />\n"
         "  </standard_surface>\n"
         "  <surfacematerial name=\"M_" + n + "\" type=\"material\">\n"
         "    <input name=\"surfaceshader\" type=\"surfaceshader\" nodename=\"SR_" + n + "\" />\n"
         "  </surfacematerial>\n"
         "</materialx>\n";
}

}  // namespace

const std::vector<std::string>& map_set_formats() {
  static const std::vector<std::string> formats = {"mtlx", "unreal", "unity", "blender"};
  return formats;
}

namespace {

std::vector<ExportFile> map_set(const MapImages& maps, const std::string& format,
                                const std::string& name, int bits) {
  bool known = false;
  for (const auto& f : map_set_formats()) known = known || f == format;
  if (!known) throw Error(ErrorCode::kInvalidArgument, "unknown map set format '" + format + "'");
  if (bits != 8 && bits != 16)
    throw Error(ErrorCode::kInvalidArgument, "map sets are 8- or 16-bit PNGs");
  const MetalRough mr = metal_rough(maps);
  const std::string n = safe_name(name);
  const int w = mr.base.cols;
  const cv::Mat z = height_from_normals(unit_normals(mr.normal));
  const std::vector<uint8_t> height = tag_linear(encode_height_png(z).png);
  const cv::Mat ao = ambient_occlusion(z, 2.0 / w);
  auto srgb = [bits](const cv::Mat& m) { return tag_srgb(encode_png(quantize(m, bits, true))); };
  auto linear = [bits](const cv::Mat& m) { return tag_linear(encode_png(quantize(m, bits, false))); };

  std::vector<ExportFile> files;
  if (format == "mtlx") {
    const double scale = std::max(1.0, mr.max_dielectric_f0 / kDielectricF0);
    const cv::Mat spec = mr.f0 * (1.0 / (kDielectricF0 * scale));
    const std::string doc = mtlx_document(n, scale);
    files = {{n + ".mtlx", std::vector<uint8_t>(doc.begin(), doc.end())},
             {"base_color.png", srgb(mr.base)},
             {"metalness.png", linear(mr.metalness)},
             {"roughness.png", linear(mr.roughness)},
             {"specular_color.png", srgb(spec)},
             {"normal.png", linear(mr.normal)}};
  } else if (format == "unreal") {
    cv::Mat orm;
    cv::merge(std::vector<cv::Mat>{ao, mr.roughness, mr.metalness}, orm);
    files = {{"T_" + n + "_BaseColor.png", srgb(mr.base)},
             {"T_" + n + "_Normal.png", linear(flip_green(mr.normal))},
             {"T_" + n + "_ORM.png", linear(orm)},
             {"T_" + n + "_Height.png", height}};
  } else if (format == "unity") {
    cv::Mat ms;
    cv::merge(std::vector<cv::Mat>{mr.metalness, mr.metalness, mr.metalness, 1.0 - mr.roughness}, ms);
    files = {{n + "_Albedo.png", srgb(mr.base)},
             {n + "_MetallicSmoothness.png", linear(ms)},
             {n + "_Normal.png", linear(mr.normal)},
             {n + "_Occlusion.png", linear(ao)},
             {n + "_Height.png", height}};
  } else {  // blender
    files = {{"base_color.png", srgb(mr.base)},
             {"metallic.png", linear(mr.metalness)},
             {"roughness.png", linear(mr.roughness)},
             {"normal.png", linear(mr.normal)},
             {"specular.png", srgb(mr.f0)},
             {"ao.png", linear(ao)},
             {"height.png", height}};
  }
  return files;
}

}  // namespace

std::vector<ExportFile> export_map_set(const MapPngs& maps, const std::string& format,
                                       const std::string& name) {
  return map_set(decode_maps(maps), format, name, 8);
}

std::vector<ExportFile> export_map_set(const MapFloats& maps, const std::string& format,
                                       const std::string& name, int bits) {
  return map_set(maps_from_floats(maps), format, name, bits);
}

}  // namespace flashmat
