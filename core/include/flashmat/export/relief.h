// Relief and tiling for a capture's maps, torch-free (OpenCV): a height map integrated from
// the normals, ambient occlusion from that height, and seamless tiling of a whole map set.
// Conventions are the maps' own (docs/conventions.md): normals (n+1)/2, OpenGL (+Y up the
// image), the material plane [-1,1]^2, so one texel of a W-wide map is 2/W plane units.
//
// - Height: Frankot-Chellappa, the least-squares surface whose gradients best match the
//   normals' slopes (dz/dx = -nx/nz, dz/dy = -ny/nz), solved in the Fourier domain over the
//   map mirrored to 2W x 2H (so a map that does not tile gets no wrap-around artefacts).
//   Heights are in plane units with mean 0; a 1 m glb plane is 2 plane units wide.
// - Ambient occlusion: the share of the hemisphere above each texel that the height field
//   does not hide, from horizon angles along 16 directions out to a radius in texels.
// - Tiling: each map cross-faded with itself rolled, first along x, then along y, with
//   weights that reach 1 at the edges: opposite edges then come from neighbouring texels, so
//   the map wraps without a seam. Where the roll cuts (TileCut) is chosen in the middle half
//   of each axis where the material changes least between neighbouring columns (rows), over
//   every map of the set together, so the new edge is no harsher than an ordinary step and
//   all maps of one material are cut at the same place (a fixed half-size roll would put the
//   edge through the photo's centre, where the flash highlight leaves the strongest
//   gradients). The price is a softer blend band near the edges; normals are renormalised.
// Functions are pure and thread-safe. Bad input throws flashmat::Error (kInvalidArgument for
// wrong shapes, kCorruptImage for PNGs that do not decode).
#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <vector>

namespace flashmat {

// unit_normals: CV_32FC3, channels (x, y, z) in the maps' convention, z > 0.
// -> CV_32FC1 height in plane units, mean 0.
cv::Mat height_from_normals(const cv::Mat& unit_normals);

struct AoOptions {
  int radius_texels = 24;  // how far a texel looks for what occludes it; 1-256
  int directions = 16;     // azimuths sampled; 4-64
};

// height: CV_32FC1 in plane units (as from height_from_normals); texel_size: plane units per
// texel (2 / width for a capture's maps). -> CV_32FC1 in [0, 1], 1 = nothing occludes.
cv::Mat ambient_occlusion(const cv::Mat& height, double texel_size, const AoOptions& options = {});

// Where the tiled maps' wrap-around edges come from: the new left | right edges are the
// original's columns x | x - 1, the new top | bottom edges its rows y | y - 1.
struct TileCut {
  int x = 0, y = 0;
};
// The cut for a set of maps of one material (same size, CV_32F, 1-4 channels, at least 8x8):
// in [size/4, 3 size/4] on each axis, the column (row) pair whose mean absolute step, each
// map's relative to its own mean step and summed over the maps, is smallest.
TileCut choose_tile_cut(const std::vector<cv::Mat>& maps);

// A map made to wrap around without a seam (above), cut at `cut` (or at choose_tile_cut of
// this map alone). `renormalise`: the channels are encoded normals ((n+1)/2); they are
// renormalised after the blend.
cv::Mat make_tileable(const cv::Mat& map, bool renormalise, const TileCut& cut);
cv::Mat make_tileable(const cv::Mat& map, bool renormalise);

// The same on a material's maps stored as planes ([channel][row][column] floats, as
// svbrdf.bin and [1,C,H,W] tensors hold them): each group (channels first .. first + count -
// 1) is one map; all groups are cut at one choose_tile_cut of them all.
struct PlaneGroup {
  int first = 0, count = 1;
  bool normals = false;  // encoded normals, renormalised
};
void make_planes_tileable(float* planes, int width, int height,
                          const std::vector<PlaneGroup>& groups);
// The same on a whole SVBRDF's 10 planes, laid out as svbrdf.bin and export.h's MapFloats
// hold them: normal (n + 1) / 2 (3), diffuse (3), roughness (1), specular (3).
void make_svbrdf_planes_tileable(float* planes, int width, int height);

// The mean jump across the wrap-around edges over the mean step between neighbouring texels
// (both horizontal and vertical, all channels): ~1 for a map that tiles, well above 1 for one
// that does not (issue 16's criterion is <= 1.2).
double seam_ratio(const cv::Mat& map);

// ---- On stored map PNGs ------------------------------------------------------------------

// normal.png as stored -> unit normals (CV_32FC3, x y z).
cv::Mat decode_normal_png(const std::vector<uint8_t>& png);
// Encoded normals ((n + 1) / 2, CV_32FC3) -> unit normals; mid-grey (no direction) is +z.
cv::Mat unit_normals(const cv::Mat& encoded);

struct HeightPng {
  std::vector<uint8_t> png;  // 16-bit grey, 0 = lowest, 65535 = highest
  double min_plane_units = 0, max_plane_units = 0;  // what 0 and 65535 stand for
};
// A height map (CV_32FC1 plane units, as from height_from_normals) as that 16-bit PNG.
HeightPng encode_height_png(const cv::Mat& height);
// The height of a stored normal map, as a 16-bit PNG over its own range (recorded in the PNG's
// tEXt chunk "flashmat:height-range" as "min max" plane units, and returned).
HeightPng height_png(const std::vector<uint8_t>& normal_png);
// Ambient occlusion of a stored normal map (through its height) as an 8-bit grey PNG.
std::vector<uint8_t> ambient_occlusion_png(const std::vector<uint8_t>& normal_png,
                                           const AoOptions& options = {});
// Both from one decode and one integration, for callers that want the pair.
struct ReliefPngs {
  HeightPng height;
  std::vector<uint8_t> ao;
};
ReliefPngs relief_pngs(const std::vector<uint8_t>& normal_png, const AoOptions& options = {});

}  // namespace flashmat
