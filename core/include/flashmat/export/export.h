// Exports of a capture's maps into formats other tools read. Torch-free: it works on the four
// map PNGs as stored (normal, diffuse, roughness, specular: docs/conventions.md), so the
// server exports stored captures without the network.
//
// glb (glTF 2.0 binary): one square plane PLANE_SIZE metres wide in the XY plane facing +Z,
// UVs with the image's row 0 at +Y, and one material, metallic-roughness with
// KHR_materials_specular, every texture embedded as PNG:
// - metal or not, per texel, from the specular/diffuse regime: dielectrics have a grey F0
//   near 0.04 (under 0.1 for nearly every material) and carry their colour in the diffuse,
//   metals have a bright, often coloured F0 and almost no diffuse. metalness =
//   smoothstep(0.12, 0.3, luminance(F0)) * smoothstep(0.5, 0.8, lum(F0) / (lum(F0) + lum(diffuse))).
// - baseColor = mix(diffuse, F0, metalness), sRGB; metallicRoughness: G = roughness (the map's r
//   is glTF's perceptual roughness: alpha = r^2 in both), B = metalness;
// - the dielectric F0 through KHR_materials_specular: with the default IOR 1.5 a glTF
//   dielectric's F0 is 0.04 x specularColor, so specularColor = F0 / 0.04, stored as a texture
//   scaled into [0, 1] and a specularColorFactor that scales it back;
// - normalTexture: the normal map as is (glTF's tangent space is ours: +X right, +Y up).
// Contract: throws Error(kCorruptImage) when a PNG does not decode or the maps differ in size.
// Thread-safe (no state).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace flashmat {

struct MapPngs {
  std::vector<uint8_t> normal, diffuse, roughness, specular;  // as the service stores them
};

// The maps at full precision, as svbrdf.bin keeps them (16 bits a value): planes
// [channel][row][column] of normal (n + 1) / 2 (3), diffuse (3, linear), roughness (1) and
// specular (3, linear), every value in [0, 1].
struct MapFloats {
  int width = 0, height = 0;
  std::vector<float> planes;  // 10 * width * height
};

struct GlbOptions {
  double plane_size_m = 1.0;  // side of the square plane, metres
  std::string name = "flashmat capture";
};

std::vector<uint8_t> export_glb(const MapPngs& maps, const GlbOptions& options = {});

// The metalness rule above for one texel: linear F0 and diffuse (RGB).
double metalness(const float specular[3], const float diffuse[3]);

// ---- Map sets: PNGs for a tool, named and packed as it expects -----------------------------
// Every PNG is 8-bit, or 16-bit on request (height is always 16-bit), and tagged with its
// colour space: sRGB chunk for colour
// (base colour, specular colour), gAMA 1.0 for data (normal, roughness, metalness, packed,
// AO, height). Base colour and metalness follow the rule above; AO and height come from the
// normals (relief.h). Formats:
//   mtlx     NAME.mtlx, a MaterialX 1.38 standard_surface over base_color, metalness,
//            roughness (specular_roughness), specular_color (F0 / 0.04, with `specular` the
//            scale when F0 exceeds 0.04) and normal (a normalmap node, tangent space) PNGs
//   unreal   T_NAME_BaseColor, T_NAME_Normal (DirectX: green flipped), T_NAME_ORM (R ambient
//            occlusion, G roughness, B metalness), T_NAME_Height
//   unity    NAME_Albedo, NAME_MetallicSmoothness (RGB metalness, A smoothness = 1 -
//            roughness), NAME_Normal (OpenGL), NAME_Occlusion, NAME_Height
//   blender  base_color, metallic, roughness, normal (OpenGL), specular (F0), ao, height
struct ExportFile {
  std::string name;
  std::vector<uint8_t> bytes;
};
const std::vector<std::string>& map_set_formats();  // mtlx, unreal, unity, blender
// `name`: letters, digits, '_' and '-' are kept, anything else becomes '_'.
// Throws Error(kInvalidArgument) for an unknown format, kCorruptImage for maps that do not
// decode or differ in size.
std::vector<ExportFile> export_map_set(const MapPngs& maps, const std::string& format,
                                       const std::string& name);
// The same from full-precision maps, every PNG `bits` (8 or 16) deep: 16 keeps what 8-bit
// PNGs round away (normals in steps of ~0.45 degrees, roughness in 1/255). kInvalidArgument
// also for other depths and malformed planes.
std::vector<ExportFile> export_map_set(const MapFloats& maps, const std::string& format,
                                       const std::string& name, int bits);

}  // namespace flashmat
