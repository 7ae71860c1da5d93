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

// The material's textures as glTF wants them, from the maps.
struct GlbTextures {
  std::vector<uint8_t> base, metal_rough, specular;  // the normal map is taken as it is
  double specular_scale = 1;                         // KHR_materials_specular's factor
};

GlbTextures glb_textures(const MapPngs& maps) {
  const MetalRough mr = metal_rough(decode_maps(maps));
  const int h = mr.base.rows, w = mr.base.cols;
  // glTF packs metalness in B and roughness in G of one texture (R unused: no occlusion).
  cv::Mat orm(h, w, CV_32FC3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      orm.at<cv::Vec3f>(y, x) = {1.f, mr.roughness.at<float>(y, x), mr.metalness.at<float>(y, x)};
  // specularColor = F0 / 0.04 may exceed 1: the texture holds it divided by `scale`.
  GlbTextures t;
  t.specular_scale = std::max(1.0, mr.max_dielectric_f0 / kDielectricF0);
  t.base = encode_png(quantize(mr.base, 8, true));
  t.metal_rough = encode_png(quantize(orm, 8, false));
  t.specular = encode_png(quantize(mr.f0 * (1.0 / (kDielectricF0 * t.specular_scale)), 8, true));
  return t;
}

// The plane, `size` metres square: 4 vertices, 2 triangles, UV row 0 (v = 0) at +Y. Appends
// its data to `buffer`; returns its accessors (POSITION 0, NORMAL 1, TANGENT 2, TEXCOORD_0 3,
// indices 4).
json plane_accessors(Buffer& buffer, double size) {
  const float half = float(size / 2);
  const float positions[] = {-half, -half, 0, half, -half, 0, half, half, 0, -half, half, 0};
  const float normals[] = {0, 0, 1, 0, 0, 1, 0, 0, 1, 0, 0, 1};
  const float tangents[] = {1, 0, 0, 1, 1, 0, 0, 1, 1, 0, 0, 1, 1, 0, 0, 1};
  const float uvs[] = {0, 1, 1, 1, 1, 0, 0, 0};
  const uint16_t indices[] = {0, 1, 2, 0, 2, 3};
  constexpr int kArray = 34962, kElements = 34963, kFloat = 5126, kUnsignedShort = 5123;
  auto accessor = [](int view, const char* type, int count, int component) {
    return json{{"bufferView", view}, {"componentType", component}, {"count", count},
                {"type", type}};
  };
  json acc = json::array();
  json position = accessor(buffer.add(positions, sizeof positions, kArray), "VEC3", 4, kFloat);
  position["min"] = {-half, -half, 0};
  position["max"] = {half, half, 0};
  acc.push_back(position);
  acc.push_back(accessor(buffer.add(normals, sizeof normals, kArray), "VEC3", 4, kFloat));
  acc.push_back(accessor(buffer.add(tangents, sizeof tangents, kArray), "VEC4", 4, kFloat));
  acc.push_back(accessor(buffer.add(uvs, sizeof uvs, kArray), "VEC2", 4, kFloat));
  acc.push_back(
      accessor(buffer.add(indices, sizeof indices, kElements), "SCALAR", 6, kUnsignedShort));
  return acc;
}

// The GLB container: header, the JSON chunk (space-padded), the binary chunk (zero-padded).
std::vector<uint8_t> glb_container(json gltf, Buffer& buffer) {
  while (buffer.bytes.size() % 4) buffer.bytes.push_back(0);
  gltf["buffers"] = {{{"byteLength", buffer.bytes.size()}}};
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

}  // namespace

std::vector<uint8_t> export_glb(const MapPngs& maps, const GlbOptions& options) {
  const GlbTextures tex = glb_textures(maps);
  Buffer buffer;
  const json accessors = plane_accessors(buffer, options.plane_size_m);
  json images = json::array(), textures = json::array();
  auto add_image = [&](const std::vector<uint8_t>& png, const std::string& name) {
    const int view = buffer.add(png.data(), png.size());
    images.push_back({{"bufferView", view}, {"mimeType", "image/png"}, {"name", name}});
    textures.push_back({{"sampler", 0}, {"source", int(images.size()) - 1}});
    return int(textures.size()) - 1;
  };
  const int base_tex = add_image(tex.base, "baseColor");
  const int orm_tex = add_image(tex.metal_rough, "metallicRoughness");
  const int normal_tex = add_image(maps.normal, "normal");
  const int spec_tex = add_image(tex.specular, "specularColor");
  const double scale = tex.specular_scale;

  const json gltf = {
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
      {"accessors", accessors},
      {"bufferViews", buffer.views},
  };
  return glb_container(gltf, buffer);
}

}  // namespace flashmat
