// PNG map sets for MaterialX, Unreal, Unity and Blender; see export.h for names and packing.
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <string>

#include "flashmat/error.h"
#include "flashmat/export.h"
#include "flashmat/relief.h"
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

cv::Mat flip_green(const cv::Mat& normal_rgb8) {
  cv::Mat out = normal_rgb8.clone();
  for (int y = 0; y < out.rows; ++y)
    for (int x = 0; x < out.cols; ++x) {
      uint8_t& g = out.at<cv::Vec3b>(y, x)[1];
      g = uint8_t(255 - g);
    }
  return out;
}

cv::Mat decode_grey(const std::vector<uint8_t>& png) {
  cv::Mat m = cv::imdecode(png, cv::IMREAD_GRAYSCALE);
  if (m.empty()) throw Error(ErrorCode::kCorruptImage, "a derived map does not decode");
  return m;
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
         "<!-- flashmat capture " + n + ": a MaterialX standard_surface (see flashmat/export.h) -->\n"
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

std::vector<ExportFile> export_map_set(const MapPngs& maps, const std::string& format,
                                       const std::string& name) {
  bool known = false;
  for (const auto& f : map_set_formats()) known = known || f == format;
  if (!known) throw Error(ErrorCode::kInvalidArgument, "unknown map set format '" + format + "'");
  const MetalRough mr = metal_rough(maps);
  const std::string n = safe_name(name);
  const int h = mr.base_srgb8.rows, w = mr.base_srgb8.cols;
  const ReliefPngs relief = relief_pngs(maps.normal);
  const std::vector<uint8_t> height = tag_linear(relief.height.png);
  const cv::Mat ao = decode_grey(relief.ao);
  auto srgb = [](const cv::Mat& m) { return tag_srgb(encode_png(m)); };
  auto linear = [](const cv::Mat& m) { return tag_linear(encode_png(m)); };

  std::vector<ExportFile> files;
  if (format == "mtlx") {
    const double scale = std::max(1.0, mr.max_dielectric_f0 / kDielectricF0);
    cv::Mat spec(h, w, CV_8UC3);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        for (int c = 0; c < 3; ++c)
          spec.at<cv::Vec3b>(y, x)[c] = to_srgb8(mr.f0.at<cv::Vec3f>(y, x)[c] / kDielectricF0 / scale);
    const std::string doc = mtlx_document(n, scale);
    files = {{n + ".mtlx", std::vector<uint8_t>(doc.begin(), doc.end())},
             {"base_color.png", srgb(mr.base_srgb8)},
             {"metalness.png", linear(mr.metalness8)},
             {"roughness.png", linear(mr.roughness8)},
             {"specular_color.png", srgb(spec)},
             {"normal.png", linear(mr.normal8)}};
  } else if (format == "unreal") {
    cv::Mat orm(h, w, CV_8UC3);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        orm.at<cv::Vec3b>(y, x) = {ao.at<uint8_t>(y, x), mr.roughness8.at<uint8_t>(y, x),
                                   mr.metalness8.at<uint8_t>(y, x)};
    files = {{"T_" + n + "_BaseColor.png", srgb(mr.base_srgb8)},
             {"T_" + n + "_Normal.png", linear(flip_green(mr.normal8))},
             {"T_" + n + "_ORM.png", linear(orm)},
             {"T_" + n + "_Height.png", height}};
  } else if (format == "unity") {
    cv::Mat ms(h, w, CV_8UC4);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const uint8_t m = mr.metalness8.at<uint8_t>(y, x);
        ms.at<cv::Vec4b>(y, x) = {m, m, m, uint8_t(255 - mr.roughness8.at<uint8_t>(y, x))};
      }
    files = {{n + "_Albedo.png", srgb(mr.base_srgb8)},
             {n + "_MetallicSmoothness.png", linear(ms)},
             {n + "_Normal.png", linear(mr.normal8)},
             {n + "_Occlusion.png", linear(ao)},
             {n + "_Height.png", height}};
  } else {  // blender
    cv::Mat f0(h, w, CV_8UC3);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        for (int c = 0; c < 3; ++c) f0.at<cv::Vec3b>(y, x)[c] = to_srgb8(mr.f0.at<cv::Vec3f>(y, x)[c]);
    files = {{"base_color.png", srgb(mr.base_srgb8)},
             {"metallic.png", linear(mr.metalness8)},
             {"roughness.png", linear(mr.roughness8)},
             {"normal.png", linear(mr.normal8)},
             {"specular.png", srgb(f0)},
             {"ao.png", linear(ao)},
             {"height.png", height}};
  }
  return files;
}

}  // namespace flashmat
