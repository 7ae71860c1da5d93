// The SVBRDF type every module shares: four maps as float tensors in linear values, and the
// conversion to and from the network's 9-channel encoding.
//
// Conventions (see docs/conventions.md):
//   - Tensors are [B,C,H,W], float32, on any device. Row 0 is the top of the image (+y).
//   - normal: unit vectors in tangent space, +z out of the plane, OpenGL convention (+y up).
//   - diffuse, specular: linear albedo in [0,1]; roughness in [0,1] (alpha = roughness^2).
//   - Network encoding: 9 channels in [-1,1]: (nx, ny) slopes, diffuse RGB, roughness,
//     specular RGB. The normal is normalize(kNormalSlopeScale * x, kNormalSlopeScale * y, 1);
//     the other maps are (t + 1) / 2.
#pragma once

#include <ATen/ATen.h>

namespace flashmat {

// Scale on the network's normal channels before normalising (the follow-up code's 3): lets a
// tanh output reach slopes up to ~72 degrees instead of 45.
constexpr double kNormalSlopeScale = 3.0;

struct Svbrdf {
  at::Tensor normal;     // [B,3,H,W] unit vectors
  at::Tensor diffuse;    // [B,3,H,W] linear albedo
  at::Tensor roughness;  // [B,1,H,W]
  at::Tensor specular;   // [B,3,H,W] linear albedo

  int64_t batch() const { return diffuse.size(0); }
  int64_t height() const { return diffuse.size(2); }
  int64_t width() const { return diffuse.size(3); }

  Svbrdf to(const at::TensorOptions& options) const;
  // Batch elements [start, start + length).
  Svbrdf slice(int64_t start, int64_t length) const;
  // Throws Error(kInvalidArgument) when shapes or channel counts disagree.
  void check() const;
};

// Angle between each unit normal [B,3,H,W] and +z, in degrees: [B,1,H,W]. The relief
// statistics (flashmat-synth --stats, the relief suite) are percentiles of it.
at::Tensor tilt_degrees(const at::Tensor& normal);

// Lengths of the 3-vectors along dimension -3 ([B,3,H,W] -> [B,1,H,W], or [3,H,W] ->
// [1,H,W]), and those vectors scaled to unit length (lengths below `min_length` taken as
// `min_length`). Elementwise over the three channel planes: a norm over the channel dimension
// takes torch's strided reduction path, several times slower at large sizes.
at::Tensor vector_length(const at::Tensor& v);
at::Tensor unit_length(const at::Tensor& v, double min_length = 0.0);

// Unit normals [B,3,H,W] with their slopes (n_x / n_z, n_y / n_z) times `gain`, renormalised:
// 0 flattens them, 1 keeps them. `gain` is a scalar tensor or broadcasts against [B,1,H,W]
// (one gain per sample: [B,1,1,1]). Expects n_z > 0, as every map here has.
at::Tensor scale_slopes(const at::Tensor& normal, const at::Tensor& gain);

// Concatenate along the batch dimension.
Svbrdf cat(const std::vector<Svbrdf>& parts);

// A flat, constant material: useful for tests and for the naive baseline.
Svbrdf constant_svbrdf(int64_t batch, int64_t height, int64_t width, double diffuse,
                       double roughness, double specular,
                       const at::TensorOptions& options = at::kFloat);

// Maps -> [B,9,H,W] in [-1,1], the network's target encoding (inverse of decode_network, up to
// clamping of slopes steeper than the encoding can express).
at::Tensor encode_network(const Svbrdf& maps);
// Network output (after tanh) [B,9,H,W] -> maps.
Svbrdf decode_network(const at::Tensor& encoded);

// The network's maps with their outermost texel ring replaced by the ring inside it, and the
// diffuse, roughness and specular of the outer kEdgeLevelRings rings brought to the level of
// the ring inside them (maps of at least 3 x 3 get the first, of at least 2 kEdgeLevelRings + 1
// both; smaller ones are returned as they are). The decoder's convolutions pad with zeros, so
// the outer ring is biased (a bright rim on dark diffuse maps, a seam once the maps tile), and
// on real photos unlike the training data the next few rings darken too: a frame 0.3-0.6 of the
// centre on dark varnished wood, where the photo has none (models/README.md session 29). Each
// such ring is multiplied by the ratio of the inner ring's local mean to its own, which keeps
// its texture. Normals get only the first. Inference applies it to what it returns; training
// sees the raw rings.
constexpr int64_t kEdgeLevelRings = 4;
constexpr int64_t kEdgeLevelWindow = 15;   // texels along the edge a ring's local level spans
constexpr double kEdgeLevelMaxGain = 4.0;  // the most a ring is brightened (or darkened by)
Svbrdf mend_edge_texels(const Svbrdf& maps);

// Maps in [0,1] for metrics and display: [B,10,H,W] = normal (n+1)/2, diffuse, roughness,
// specular.
at::Tensor to_unit_interval(const Svbrdf& maps);
Svbrdf from_unit_interval(const at::Tensor& packed);

}  // namespace flashmat
