// glb export; see export.h for the conversion and its rules.
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cstring>

#include "flashmat/base/error.h"
#include "flashmat/export/export.h"
#include "flashmat/photo/photo.h"  // srgb_to_linear, linear_to_srgb
#include "metal_rough.h"

namespace flashmat {
namespace {

using nlohmann::json;
using namespace export_detail;

constexpr uint32_t kGlbMagic = 0x46546C67;  // "glTF"
constexpr uint32_t kJsonChunk = 0x4E4F534A;  // "JSON"
constexpr uint32_t kBinChunk = 0x004E4942;   // "BIN\0"

// The binary buffer and its views, each 4-byte aligned.
struct Buffer {
  std::vector<uint8_t> bytes;
  json views = json::array();
  int add(const void* data, size_t size, int target = 0) {
    while (bytes.size() % 4) bytes.push_back(0);
    json view = {{"buffer", 0}, {"byteOffset", bytes.size()}, {"byteLength", size}};
    if (target) view["target"] = target;
    bytes.insert(bytes.end(), static_cast<const uint8_t*>(data),
                 static_cast<const uint8_t*>(data) + size);
    views.push_back(view);
    return int(views.size()) - 1;
  }
};

void put_u32(std::vector<uint8_t>& out, uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(uint8_t(v >> (8 * i)));
}

}  // namespace

std::vector<uint8_t> export_glb(const MapPngs& maps, const GlbOptions& options) {
  const MetalRough mr = metal_rough(decode_maps(maps));
  const int h = mr.base.rows, w = mr.base.cols;
  // glTF packs metalness in B and roughness in G of one texture (R unused: no occlusion).
  cv::Mat orm(h, w, CV_32FC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      orm.at<cv::Vec3f>(y, x) = {1.f, mr.roughness.at<float>(y, x), mr.metalness.at<float>(y, x)};
  // specularColor = F0 / 0.04 may exceed 1: the texture holds it divided by `scale`.
  const double scale = std::max(1.0, mr.max_dielectric_f0 / kDielectricF0);
  const cv::Mat spec_color = mr.f0 * (1.0 / (kDielectricF0 * scale));

  // The plane: 4 vertices, 2 triangles; UV row 0 (v = 0) at +Y.
  const float half = float(options.plane_size_m / 2);
  const float positions[] = {-half, -half, 0, half, -half, 0, half, half, 0, -half, half, 0};
  const float normals[] = {0, 0, 1, 0, 0, 1, 0, 0, 1, 0, 0, 1};
  const float tangents[] = {1, 0, 0, 1, 1, 0, 0, 1, 1, 0, 0, 1, 1, 0, 0, 1};
  const float uvs[] = {0, 1, 1, 1, 1, 0, 0, 0};
  const uint16_t indices[] = {0, 1, 2, 0, 2, 3};

  Buffer buffer;
  constexpr int kArray = 34962, kElements = 34963;
  const int pos_view = buffer.add(positions, sizeof positions, kArray);
  const int nrm_view = buffer.add(normals, sizeof normals, kArray);
  const int tan_view = buffer.add(tangents, sizeof tangents, kArray);
  const int uv_view = buffer.add(uvs, sizeof uvs, kArray);
  const int idx_view = buffer.add(indices, sizeof indices, kElements);
  json images = json::array(), textures = json::array();
  auto add_image = [&](const std::vector<uint8_t>& png, const std::string& name) {
    const int view = buffer.add(png.data(), png.size());
    images.push_back({{"bufferView", view}, {"mimeType", "image/png"}, {"name", name}});
    textures.push_back({{"sampler", 0}, {"source", int(images.size()) - 1}});
    return int(textures.size()) - 1;
  };
  const int base_tex = add_image(encode_png(quantize(mr.base, 8, true)), "baseColor");
  const int orm_tex = add_image(encode_png(quantize(orm, 8, false)), "metallicRoughness");
  const int normal_tex = add_image(maps.normal, "normal");
  const int spec_tex = add_image(encode_png(quantize(spec_color, 8, true)), "specularColor");

  auto accessor = [](int view, const char* type, int count, int component) {
    return json{{"bufferView", view}, {"componentType", component}, {"count", count},
                {"type", type}};
  };
  json acc = json::array();
  json position = accessor(pos_view, "VEC3", 4, 5126);
  position["min"] = {-half, -half, 0};
  position["max"] = {half, half, 0};
  acc.push_back(position);
  acc.push_back(accessor(nrm_view, "VEC3", 4, 5126));
  acc.push_back(accessor(tan_view, "VEC4", 4, 5126));
  acc.push_back(accessor(uv_view, "VEC2", 4, 5126));
  acc.push_back(accessor(idx_view, "SCALAR", 6, 5123));

  json gltf = {
      {"asset", {{"version", "2.0"}, {"generator", "flashmat"}}},
      {"extensionsUsed", {"KHR_materials_specular"}},
      {"scene", 0},
      {"scenes", {{{"nodes", {0}}}}},
      {"nodes", {{{"mesh", 0}, {"name", options.name}}}},
      {"meshes",
       {{{"name", options.name},
         {"primitives",
          {{{"attributes", {{"POSITION", 0}, {"NORMAL", 1}, {"TANGENT", 2}, {"TEXCOORD_0", 3}}},
            {"indices", 4},
            {"material", 0}}}}}}},
      {"materials",
       {{{"name", options.name},
         {"pbrMetallicRoughness",
          {{"baseColorTexture", {{"index", base_tex}}},
           {"metallicRoughnessTexture", {{"index", orm_tex}}}}},
         {"normalTexture", {{"index", normal_tex}}},
         {"extensions",
          {{"KHR_materials_specular",
            {{"specularColorTexture", {{"index", spec_tex}}},
             {"specularColorFactor", {scale, scale, scale}}}}}}}}},
      {"samplers", {{{"magFilter", 9729}, {"minFilter", 9987}, {"wrapS", 10497}, {"wrapT", 10497}}}},
      {"images", images},
      {"textures", textures},
      {"accessors", acc},
      {"bufferViews", buffer.views},
      {"buffers", {{{"byteLength", 0}}}},
  };
  while (buffer.bytes.size() % 4) buffer.bytes.push_back(0);
  gltf["buffers"][0]["byteLength"] = buffer.bytes.size();
  std::string text = gltf.dump();
  while (text.size() % 4) text.push_back(' ');

  std::vector<uint8_t> out;
  put_u32(out, kGlbMagic);
  put_u32(out, 2);
  put_u32(out, uint32_t(12 + 8 + text.size() + 8 + buffer.bytes.size()));
  put_u32(out, uint32_t(text.size()));
  put_u32(out, kJsonChunk);
  out.insert(out.end(), text.begin(), text.end());
  put_u32(out, uint32_t(buffer.bytes.size()));
  put_u32(out, kBinChunk);
  out.insert(out.end(), buffer.bytes.begin(), buffer.bytes.end());
  return out;
}

}  // namespace flashmat
