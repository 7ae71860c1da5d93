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

// The network's maps with their outermost texel ring replaced by the ring inside it (maps of
// at least 3 x 3; smaller ones are returned as they are). The decoder's convolutions pad
// with zeros, so the outer ring is biased (a bright rim on dark diffuse maps, a seam once the
// maps tile); the ring inside it already sees real texels on every side. Inference applies it
// to what it returns; training sees the raw ring.
Svbrdf mend_edge_texels(const Svbrdf& maps);

// Maps in [0,1] for metrics and display: [B,10,H,W] = normal (n+1)/2, diffuse, roughness,
// specular.
at::Tensor to_unit_interval(const Svbrdf& maps);
Svbrdf from_unit_interval(const at::Tensor& packed);

}  // namespace flashmat
