// Map I/O: PNG files and bytes for images and SVBRDF maps, the exported map set, and the
// paper's dataset format (one PNG of five tiles). The server stores the byte forms in SQLite;
// the trainer reads datasets through DatasetFolder. Every failure is a flashmat::Error.
//
// Storage conventions (docs/conventions.md has the reasons):
//   - Exported map sets (write_maps / encode_map_png): diffuse and specular sRGB-encoded, as
//     glTF and MaterialX expect of colour textures; roughness (grey) and normal linear. Normal
//     stored as (n+1)/2, OpenGL convention (+y up the image) unless NormalConvention::kDirectX,
//     which flips the green channel. Reading takes the same options and undoes them.
//   - Dataset samples (the paper's format): input | normal | diffuse | roughness | specular,
//     square tiles side by side. The input tile is the sRGB-encoded photo and is returned
//     linear; normal (n+1)/2; diffuse, roughness (grey RGB) and specular stored linear, as the
//     paper's code uses them (no gamma step).
// Functions are reentrant; nothing here holds global state.
#pragma once

#include <ATen/ATen.h>

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "flashmat/maps/svbrdf.h"

namespace flashmat {

// ---- Single images ----------------------------------------------------------------------

struct PngOptions {
  int bit_depth = 8;                // written sample depth, 8 or 16 (reading accepts either)
  bool srgb = false;                // write: sRGB-encode linear values; read: decode sRGB to linear
  int64_t max_pixels = 64'000'000;  // read: declared width*height above this is refused
};

// image: [C,H,W] with C = 1 or 3, values in [0,1] (clamped; NaN written as 0), any device
// and floating type. Throws kInvalidArgument for other shapes or bit depths.
std::vector<uint8_t> encode_png(const at::Tensor& image, const PngOptions& options = {});
void write_png(const std::filesystem::path& path, const at::Tensor& image,
               const PngOptions& options = {});
// A linear [3,H,W] image as the 8-bit sRGB JPEG a phone stores (quality 1-100).
std::vector<uint8_t> encode_jpeg(const at::Tensor& image, int quality = 92);
void write_jpeg(const std::filesystem::path& path, const at::Tensor& image, int quality = 92);
// A whole file; kIoError (message names the path) when missing, a folder, or unreadable.
std::vector<uint8_t> read_file_bytes(const std::filesystem::path& path);

// -> [C,H,W] float32 on the CPU, values in [0,1]. channels: 0 keeps what is stored (1 for
// grey, 3 for colour; alpha dropped), 1 averages colour to grey, 3 expands grey.
// Throws kEmptyInput, kNotAnImage (not a PNG), kImageTooLarge, kCorruptImage; files also
// kIoError when missing or unreadable.
at::Tensor decode_png(const std::vector<uint8_t>& bytes, const PngOptions& options = {},
                      int channels = 0);
at::Tensor read_png(const std::filesystem::path& path, const PngOptions& options = {},
                    int channels = 0);

// Exact piecewise sRGB curves on tensors (inputs clamped to [0,1]); gradients stay finite.
at::Tensor srgb_to_linear(const at::Tensor& encoded);
at::Tensor linear_to_srgb(const at::Tensor& linear);
// Rec. 709 luminance of linear RGB [B,3,H,W] -> [B,1,H,W].
at::Tensor luminance(const at::Tensor& rgb);

// ---- Exported map sets ------------------------------------------------------------------

enum class NormalConvention {
  kOpenGl,   // green = +y up the image (glTF, Blender, MaterialX)
  kDirectX,  // green = +y down the image (Unreal, 3ds Max); green flipped on disk
};

enum class MapKind { kNormal, kDiffuse, kRoughness, kSpecular };

struct MapIoOptions {
  int bit_depth = 8;        // written sample depth, 8 or 16
  bool srgb_albedo = true;  // diffuse and specular sRGB-encoded on disk; false = linear
  NormalConvention normal_convention = NormalConvention::kOpenGl;
};

// "normal.png", "diffuse.png", "roughness.png", "specular.png".
const char* map_file_name(MapKind kind);

// One map of a batch-1 SVBRDF as PNG bytes (roughness as a one-channel grey PNG). Throws
// kInvalidArgument for a batch other than 1 or malformed maps.
std::vector<uint8_t> encode_map_png(const Svbrdf& maps, MapKind kind,
                                    const MapIoOptions& options = {});
// -> [1,C,H,W] in the map's own values: unit normals (renormalised after quantisation; a
// vector shorter than 0.01, such as mid-grey, becomes +z), linear albedos, roughness with
// C = 1 (colour PNGs averaged).
at::Tensor decode_map_png(const std::vector<uint8_t>& bytes, MapKind kind,
                          const MapIoOptions& options = {});

// Writes the four map files into `dir` (created if missing); throws kIoError on failure.
void write_maps(const std::filesystem::path& dir, const Svbrdf& maps,
                const MapIoOptions& options = {});
// Reads the four map files; kCorruptImage when their sizes disagree.
Svbrdf read_maps(const std::filesystem::path& dir, const MapIoOptions& options = {});

// ---- The paper's dataset format -----------------------------------------------------------

struct DatasetSample {
  at::Tensor input;  // [1,3,S,S] linear photo (the tile on disk is sRGB-encoded)
  Svbrdf maps;       // batch 1, S x S, linear
};

struct DatasetOptions {
  int bit_depth = 8;  // written sample depth, 8 or 16
  // The paper's code reads the normal tile as stored, never flipping it; kDirectX is for
  // datasets exported with the other convention.
  NormalConvention normal_convention = NormalConvention::kOpenGl;
  int64_t max_pixels = 64'000'000;
};

// Throws kCorruptImage unless width == 5 * height (a grey PNG is read as grey RGB), plus what
// decode_png throws.
DatasetSample decode_dataset_sample(const std::vector<uint8_t>& bytes,
                                    const DatasetOptions& options = {});
DatasetSample read_dataset_sample(const std::filesystem::path& path,
                                  const DatasetOptions& options = {});
// Throws kInvalidArgument for non-square or mismatched tiles or a batch other than 1.
std::vector<uint8_t> encode_dataset_sample(const DatasetSample& sample,
                                           const DatasetOptions& options = {});
void write_dataset_sample(const std::filesystem::path& path, const DatasetSample& sample,
                          const DatasetOptions& options = {});

// The *.png files of one folder (not recursive, extension case-insensitive), sorted by name.
// Listing happens once, in the constructor; load() reads one file per call and is safe to
// call from several threads at once.
class DatasetFolder {
 public:
  // Throws kIoError when `dir` is not a readable directory. An empty folder gives size() 0.
  explicit DatasetFolder(const std::filesystem::path& dir, const DatasetOptions& options = {});

  size_t size() const { return files_.size(); }
  const std::filesystem::path& path(size_t index) const;  // kInvalidArgument when out of range
  // Throws what read_dataset_sample throws, with the file's path in the message.
  DatasetSample load(size_t index) const;

 private:
  std::vector<std::filesystem::path> files_;
  DatasetOptions options_;
};

}  // namespace flashmat
