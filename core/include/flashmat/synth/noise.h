// Noise and pattern primitives for the procedural materials (materials.h). Batched tensor code;
// every random number comes from an explicit generator or per-sample seed, so a seed
// reproduces a material exactly, on any device.
//
// Two kinds of primitive:
//   - fields drawn on the pixel grid: `fbm` (octaves of random low-resolution grids, upsampled)
//     and `scratches` (rasterised line segments);
//   - patterns evaluated at coordinates [B,2,H,W] (channel 0 = x, 1 = y), so a caller can
//     scale, rotate and warp them per sample: `cellular`, `tile_grid`, `weave`, `ring_distance`.
//     Their randomness comes from hashing integer lattice cells with a per-sample seed.
// Random numbers are drawn on the CPU from `gen` (a CPU generator) and moved to the target
// device, so a seed gives the same material on the CPU and on a GPU.
#pragma once

#include <ATen/ATen.h>

namespace flashmat::noise {

struct FieldShape {
  int64_t batch = 1;
  int64_t channels = 1;
  int64_t height = 256;
  int64_t width = 256;
  at::TensorOptions options = at::kFloat;  // device and dtype of the result
};

struct FbmOptions {
  double cells = 4;       // grid cells across the width at the coarsest octave (>= 1)
  int octaves = 5;        // each octave doubles the frequency; octaves finer than 1 px are dropped
  double gain = 0.5;      // amplitude ratio between successive octaves (persistence), in (0, 1]
  double stretch = 1.0;   // features are `stretch` times longer along x than along y (>= 1/16)
  bool tileable = false;  // periodic across the borders (exact when sizes are powers of two)
};

// Fractal noise [B,C,H,W], standardised per sample and channel before the final bilinear
// upsampling: mean ~0, standard deviation ~1 (0.9-1).
at::Tensor fbm(const FieldShape& shape, const FbmOptions& options, at::Generator& gen);

// Pixel-centre coordinates [1,2,H,W] of the material plane: x in (-1, 1) to the right, y in
// (-1, 1) upwards, matching render.h's plane_positions.
at::Tensor plane_coords(int64_t height, int64_t width, const at::TensorOptions& options);

// coords [1 or B,2,H,W] -> scale * R(angle) * coords + offset, per sample: scale, angle
// (radians) [B] and offset [B,2].
at::Tensor transform_coords(const at::Tensor& coords, const at::Tensor& scale,
                            const at::Tensor& angle, const at::Tensor& offset);

// Per-sample seeds [B] (int32) for the hashed patterns.
at::Tensor draw_seeds(int64_t batch, at::Generator& gen, const at::TensorOptions& options);

// Uniform [0,1) value per integer lattice cell: ix, iy are int32 tensors, seed an int32 tensor
// broadcastable to them (e.g. [B,1,1,1]); `salt` decorrelates several values of one cell.
at::Tensor cell_random(const at::Tensor& ix, const at::Tensor& iy, const at::Tensor& seed,
                       int64_t salt = 0);

// Worley / Voronoi noise over jittered points, one per unit cell of `coords`.
struct Cellular {
  at::Tensor f1;  // [B,1,H,W] distance to the nearest point (cell units)
  at::Tensor f2;  // [B,1,H,W] distance to the second nearest; f2 - f1 ~ 0 on cell edges
  at::Tensor id;  // [B,1,H,W] uniform [0,1) value (10 bits) of the nearest point's cell
};
// seed [B] int32; jitter in [0,1] moves points from the cell centres (1 = fully random).
Cellular cellular(const at::Tensor& coords, const at::Tensor& seed, double jitter = 1.0);

// Round bumps centred on the cellular points: sqrt(1 - (f1 / radius)^2), 0 outside.
at::Tensor bumps(const Cellular& cells, double radius);

// A grid of rectangular tiles, one tile = 1 unit high and `aspect` units wide, with every other
// row shifted by `row_offset` tile widths (0.5 = running bond / brick).
struct TileGrid {
  at::Tensor edge_distance;  // [B,1,H,W] distance to the tile's border (tile-height units)
  at::Tensor id;             // [B,1,H,W] uniform [0,1) per tile
  at::Tensor id2;            // [B,1,H,W] a second independent uniform per tile
  at::Tensor local;          // [B,2,H,W] position within the tile, in [0,1)^2
};
// aspect, row_offset: [B] tensors; seed [B] int32.
TileGrid tile_grid(const at::Tensor& coords, const at::Tensor& aspect, const at::Tensor& row_offset,
                   const at::Tensor& seed);

enum class WeavePattern { kPlain, kTwill, kBasket, kSatin };

// Two sets of threads, one thread per unit: warp along y, weft along x.
struct Weave {
  at::Tensor height;     // [B,1,H,W] in [0,1]: 0 in the gaps, 1 at the top of a thread
  at::Tensor warp;       // [B,1,H,W] 1 where a warp thread lies on top, 0 for weft
  at::Tensor thread_id;  // [B,1,H,W] uniform [0,1) per visible thread
  at::Tensor along;      // [B,1,H,W] coordinate along the visible thread (thread units)
};
// gap: fraction of a thread's pitch left open between threads, in [0, 0.8].
Weave weave(const at::Tensor& coords, WeavePattern pattern, double gap, const at::Tensor& seed);

// Distance from a tree trunk's axis for a flat-sawn board: the trunk runs along x at a depth
// `depth` below the board, displaced by `centre` in y and tilted by `tilt` (depth change per
// unit x), plus an optional warp field [B,1,H,W] (undefined = none). centre, depth and tilt are
// [B] or [B,1,H,W] (e.g. per plank). Multiply by the ring frequency to get the ring phase.
at::Tensor ring_distance(const at::Tensor& coords, const at::Tensor& centre,
                         const at::Tensor& depth, const at::Tensor& tilt,
                         const at::Tensor& warp = {});

struct ScratchOptions {
  int count = 40;            // segments per sample
  double min_length = 0.03;  // fraction of the width
  double max_length = 0.3;
  double direction = 0.0;            // main direction (radians)
  double spread = 3.14159265358979;  // directions uniform in direction +- spread / 2
  double thickness = 1.0;            // pixels
};
// Anti-aliased coverage [B,1,H,W] in [0,1] of thin random line segments.
at::Tensor scratches(const FieldShape& shape, const ScratchOptions& options, at::Generator& gen);

// Height [B,1,H,W] in plane units (the plane is 2 wide) -> unit normals [B,3,H,W] by central
// differences, slopes multiplied by `strength` (a double or a [B] tensor). Differentiable
// with respect to the height.
at::Tensor height_to_normal(const at::Tensor& height, double strength = 1.0);
at::Tensor height_to_normal(const at::Tensor& height, const at::Tensor& strength);

}  // namespace flashmat::noise
