// SVBRDF container helpers and the network's 9-channel encoding (see svbrdf.h).
#include "flashmat/maps/svbrdf.h"

#include <cmath>
#include <string>

#include "flashmat/base/error.h"

namespace flashmat {
namespace {

void expect_channels(const at::Tensor& t, int64_t channels, const char* name) {
  if (!t.defined() || t.dim() != 4 || t.size(1) != channels) {
    throw Error(ErrorCode::kInvalidArgument,
                std::string("SVBRDF map '") + name + "' must be [B," + std::to_string(channels) +
                    ",H,W], got " + (t.defined() ? std::to_string(t.dim()) + "-d tensor"
                                                 : std::string("an undefined tensor")));
  }
}

}  // namespace

Svbrdf Svbrdf::to(const at::TensorOptions& options) const {
  return {normal.to(options), diffuse.to(options), roughness.to(options), specular.to(options)};
}

Svbrdf Svbrdf::slice(int64_t start, int64_t length) const {
  return {normal.narrow(0, start, length), diffuse.narrow(0, start, length),
          roughness.narrow(0, start, length), specular.narrow(0, start, length)};
}

void Svbrdf::check() const {
  expect_channels(normal, 3, "normal");
  expect_channels(diffuse, 3, "diffuse");
  expect_channels(roughness, 1, "roughness");
  expect_channels(specular, 3, "specular");
  for (const at::Tensor* t : {&normal, &roughness, &specular}) {
    if (t->size(0) != diffuse.size(0) || t->size(2) != diffuse.size(2) ||
        t->size(3) != diffuse.size(3)) {
      throw Error(ErrorCode::kInvalidArgument, "SVBRDF maps disagree in batch or size");
    }
  }
}

at::Tensor tilt_degrees(const at::Tensor& normal) {
  return at::acos(normal.narrow(1, 2, 1).clamp(-1, 1)) * (180.0 / M_PI);
}

Svbrdf cat(const std::vector<Svbrdf>& parts) {
  std::vector<at::Tensor> n, d, r, s;
  for (const Svbrdf& p : parts) {
    n.push_back(p.normal);
    d.push_back(p.diffuse);
    r.push_back(p.roughness);
    s.push_back(p.specular);
  }
  return {at::cat(n, 0), at::cat(d, 0), at::cat(r, 0), at::cat(s, 0)};
}

Svbrdf constant_svbrdf(int64_t batch, int64_t height, int64_t width, double diffuse,
                       double roughness, double specular, const at::TensorOptions& options) {
  at::Tensor normal = at::zeros({batch, 3, height, width}, options);
  normal.select(1, 2).fill_(1.0);
  return {normal, at::full({batch, 3, height, width}, diffuse, options),
          at::full({batch, 1, height, width}, roughness, options),
          at::full({batch, 3, height, width}, specular, options)};
}

at::Tensor vector_length(const at::Tensor& v) {
  if (v.dim() < 3 || v.size(-3) != 3) {
    throw Error(ErrorCode::kInvalidArgument, "vector lengths need 3-vectors along dimension -3");
  }
  return (v.narrow(-3, 0, 1).square() + v.narrow(-3, 1, 1).square() +
          v.narrow(-3, 2, 1).square())
      .sqrt();
}

at::Tensor unit_length(const at::Tensor& v, double min_length) {
  at::Tensor length = vector_length(v);
  if (min_length > 0) length = length.clamp_min(min_length);
  return v / length;
}

at::Tensor encode_network(const Svbrdf& maps) {
  // Slopes: n = normalize(k x, k y, 1)  =>  x = nx / (k nz). Near-grazing normals clamp.
  at::Tensor nz = maps.normal.narrow(1, 2, 1).clamp_min(1e-3);
  at::Tensor slopes = (maps.normal.narrow(1, 0, 2) / (kNormalSlopeScale * nz)).clamp(-1.0, 1.0);
  auto to_signed = [](const at::Tensor& t) { return t.clamp(0.0, 1.0) * 2.0 - 1.0; };
  return at::cat({slopes, to_signed(maps.diffuse), to_signed(maps.roughness),
                  to_signed(maps.specular)},
                 1);
}

Svbrdf decode_network(const at::Tensor& encoded) {
  if (encoded.dim() != 4 || encoded.size(1) != 9) {
    throw Error(ErrorCode::kInvalidArgument, "network output must be [B,9,H,W]");
  }
  at::Tensor slopes = encoded.narrow(1, 0, 2) * kNormalSlopeScale;
  at::Tensor normal = at::cat({slopes, at::ones_like(encoded.narrow(1, 0, 1))}, 1);
  normal = unit_length(normal);
  auto to_unit = [](const at::Tensor& t) { return (t + 1.0) * 0.5; };
  return {normal, to_unit(encoded.narrow(1, 2, 3)), to_unit(encoded.narrow(1, 5, 1)),
          to_unit(encoded.narrow(1, 6, 3))};
}

at::Tensor scale_slopes(const at::Tensor& normal, const at::Tensor& gain) {
  return unit_length(at::cat({normal.narrow(1, 0, 2) * gain, normal.narrow(1, 2, 1)}, 1));
}

Svbrdf mend_edge_texels(const Svbrdf& maps) {
  if (maps.height() < 3 || maps.width() < 3) return maps;
  auto mend = [](const at::Tensor& m) {
    at::Tensor out = m.clone();
    const int64_t h = m.size(2), w = m.size(3);
    out.select(2, 0).copy_(out.select(2, 1));
    out.select(2, h - 1).copy_(out.select(2, h - 2));
    out.select(3, 0).copy_(out.select(3, 1));  // the corners from the mended rows
    out.select(3, w - 1).copy_(out.select(3, w - 2));
    return out;
  };
  // The gains of the top edge's rings 0..k-1: ring k's running mean along the edge over each
  // ring's own, taken between the side frames (whose texels are biased too), the end values
  // carried into the corners. [B,C,k,W].
  const int64_t k = kEdgeLevelRings;
  auto top_gains = [k](const at::Tensor& m) {
    const int64_t span = m.size(3) - 2 * k;
    const at::Tensor rings = m.narrow(2, 0, k + 1).narrow(3, k, span).clamp_min(1e-4);
    const at::Tensor mean = at::avg_pool2d(rings, {1, kEdgeLevelWindow}, {1, 1},
                                           {0, kEdgeLevelWindow / 2}, false, false);
    const at::Tensor g = (mean.narrow(2, k, 1) / mean.narrow(2, 0, k))
                             .clamp(1.0 / kEdgeLevelMaxGain, kEdgeLevelMaxGain);
    return at::cat({g.narrow(3, 0, 1).expand({-1, -1, -1, k}), g,
                    g.narrow(3, span - 1, 1).expand({-1, -1, -1, k})},
                   3);
  };
  // Every edge's gains from the same mended map, so that turning or mirroring the maps turns
  // the result (predict_symmetrised averages over such turns); a corner texel takes the mean
  // of its two edges' gains.
  auto level = [&](const at::Tensor& m) {
    const at::Tensor out = mend(m);
    const int64_t h = m.size(2), w = m.size(3);
    if (h < 2 * k + 1 || w < 2 * k + 1) return out;
    // Each edge's k + 1 rings turned to the top (flip copies only those).
    const at::Tensor top = top_gains(out.narrow(2, 0, k + 1));
    const at::Tensor bottom = top_gains(out.narrow(2, h - k - 1, k + 1).flip({2})).flip({2});
    const at::Tensor left = top_gains(out.narrow(3, 0, k + 1).transpose(2, 3)).transpose(2, 3);
    const at::Tensor right = top_gains(out.narrow(3, w - k - 1, k + 1).flip({3}).transpose(2, 3))
                                 .transpose(2, 3)
                                 .flip({3});
    at::Tensor gain = at::ones_like(out);
    gain.narrow(2, 0, k).copy_(top);
    gain.narrow(2, h - k, k).copy_(bottom);
    gain.narrow(2, k, h - 2 * k).narrow(3, 0, k).copy_(left.narrow(2, k, h - 2 * k));
    gain.narrow(2, k, h - 2 * k).narrow(3, w - k, k).copy_(right.narrow(2, k, h - 2 * k));
    for (int64_t r0 : {int64_t(0), h - k}) {
      for (int64_t c0 : {int64_t(0), w - k}) {
        const at::Tensor rows = (r0 == 0 ? top : bottom).narrow(3, c0, k);
        const at::Tensor cols = (c0 == 0 ? left : right).narrow(2, r0, k);
        gain.narrow(2, r0, k).narrow(3, c0, k).copy_(0.5 * (rows + cols));
      }
    }
    return (out * gain).clamp_max(1.0);  // albedos and roughness stay in [0, 1]
  };
  return {mend(maps.normal), level(maps.diffuse), level(maps.roughness), level(maps.specular)};
}

at::Tensor to_unit_interval(const Svbrdf& maps) {
  return at::cat({(maps.normal + 1.0) * 0.5, maps.diffuse, maps.roughness, maps.specular}, 1);
}

Svbrdf from_unit_interval(const at::Tensor& packed) {
  if (packed.dim() != 4 || packed.size(1) != 10) {
    throw Error(ErrorCode::kInvalidArgument, "packed maps must be [B,10,H,W]");
  }
  at::Tensor normal = packed.narrow(1, 0, 3) * 2.0 - 1.0;
  normal = unit_length(normal, 1e-8);
  return {normal, packed.narrow(1, 3, 3), packed.narrow(1, 6, 1), packed.narrow(1, 7, 3)};
}

}  // namespace flashmat
