// Noise and pattern primitives; see noise.h for the contracts.
#include "flashmat/synth/noise.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "flashmat/base/error.h"

namespace flashmat::noise {
namespace {

// Periodic extension of a grid by p cells on each side (works for grids smaller than p).
at::Tensor circular_pad(const at::Tensor& x, int64_t p) {
  const int64_t h = x.size(2), w = x.size(3);
  const int64_t ry = (p + h - 1) / h, rx = (p + w - 1) / w;
  at::Tensor tiled = x.repeat({1, 1, 2 * ry + 1, 2 * rx + 1});
  return tiled.narrow(2, ry * h - p, h + 2 * p).narrow(3, rx * w - p, w + 2 * p);
}

at::Tensor resize(const at::Tensor& x, int64_t oh, int64_t ow, bool cubic) {
  return cubic ? at::upsample_bicubic2d(x, {oh, ow}, false)
               : at::upsample_bilinear2d(x, {oh, ow}, false);
}

// Upsampling that keeps a periodic grid periodic: pad circularly, upsample proportionally,
// crop. Exact when the output size is a whole multiple of the input size.
at::Tensor upsample(const at::Tensor& x, int64_t oh, int64_t ow, bool cubic, bool tileable) {
  if (!tileable) return resize(x, oh, ow, cubic);
  const int64_t p = 2, h = x.size(2), w = x.size(3);
  const double sy = double(oh) / h, sx = double(ow) / w;
  const int64_t ph = std::llround((h + 2 * p) * sy), pw = std::llround((w + 2 * p) * sx);
  at::Tensor up = resize(circular_pad(x, p), ph, pw, cubic);
  return up.narrow(2, std::llround(p * sy), oh).narrow(3, std::llround(p * sx), ow);
}

at::Tensor randn_on(at::IntArrayRef sizes, at::Generator& gen, const at::TensorOptions& options) {
  return at::randn(sizes, gen, at::kFloat).to(options);
}

// 32-bit integer hash of a lattice cell (wrapping int32 arithmetic). Two multiply-xorshift
// rounds: plenty for visual randomness, and cheap (it runs 9 times per pixel in cellular).
at::Tensor hash_cell(const at::Tensor& ix, const at::Tensor& iy, const at::Tensor& seed,
                     int64_t salt) {
  at::Tensor h = at::bitwise_xor(ix * 374761393, iy * 668265261);
  h = at::bitwise_xor(h, seed * 1274126177 + salt * 1442695041);
  h = at::bitwise_xor(h, at::bitwise_right_shift(h, 15)) * 739589141;
  return at::bitwise_xor(h, at::bitwise_right_shift(h, 13));
}

at::Tensor seed_view(const at::Tensor& seed) { return seed.to(at::kInt).view({-1, 1, 1, 1}); }

// A [B] tensor as [B,1,1,1]; a [B,1,H,W] (or other 4-d) tensor as it is.
at::Tensor per_sample(const at::Tensor& t) { return t.dim() == 4 ? t : t.reshape({-1, 1, 1, 1}); }

}  // namespace

at::Tensor fbm(const FieldShape& shape, const FbmOptions& opt, at::Generator& gen) {
  if (shape.batch < 1 || shape.channels < 1 || shape.height < 1 || shape.width < 1 ||
      !(opt.cells >= 1) || opt.octaves < 1 || !(opt.gain > 0 && opt.gain <= 1) ||
      !(opt.stretch >= 1.0 / 16)) {
    throw Error(ErrorCode::kInvalidArgument, "fbm: invalid shape or options");
  }
  const int64_t H = shape.height, W = shape.width;
  const int64_t nx0 = std::max<int64_t>(1, std::llround(opt.cells));
  const int64_t ny0 = std::max<int64_t>(1, std::llround(opt.cells * opt.stretch * H / W));
  const int64_t B = shape.batch, C = shape.channels;
  at::Tensor acc = randn_on({B, C, std::min(ny0, H), std::min(nx0, W)}, gen, shape.options);
  double amplitude = 1.0;
  for (int k = 1; k < opt.octaves; ++k) {
    const int64_t ny = std::min(ny0 << k, H), nx = std::min(nx0 << k, W);
    if (ny == acc.size(2) && nx == acc.size(3)) break;  // finer than a pixel
    amplitude *= opt.gain;
    acc = upsample(acc, ny, nx, true, opt.tileable) +
          randn_on({B, C, ny, nx}, gen, shape.options) * amplitude;
  }
  // Bicubic steps until a final bilinear stretch of at most 4x: bilinear alone leaves
  // piecewise-constant slopes that show as facets in normals derived from the field.
  while (acc.size(2) * 4 < H || acc.size(3) * 4 < W) {
    acc = upsample(acc, std::min(acc.size(2) * 2, H), std::min(acc.size(3) * 2, W), true,
                   opt.tileable);
  }
  // Standardise on the small grid (a full-resolution reduction costs as much as the rest).
  auto [var, mean] = at::var_mean(acc, {2, 3}, /*unbiased=*/false, /*keepdim=*/true);
  acc = (acc - mean) * (var + 1e-12).rsqrt();
  if (acc.size(2) != H || acc.size(3) != W) acc = upsample(acc, H, W, false, opt.tileable);
  return acc;
}

at::Tensor plane_coords(int64_t height, int64_t width, const at::TensorOptions& options) {
  at::Tensor xs = (at::arange(width, options) * 2.0 + 1.0) / double(width) - 1.0;
  at::Tensor ys = 1.0 - (at::arange(height, options) * 2.0 + 1.0) / double(height);
  return at::stack({xs.view({1, width}).expand({height, width}),
                    ys.view({height, 1}).expand({height, width})})
      .unsqueeze(0);
}

at::Tensor transform_coords(const at::Tensor& coords, const at::Tensor& scale,
                            const at::Tensor& angle, const at::Tensor& offset) {
  at::Tensor x = coords.narrow(1, 0, 1), y = coords.narrow(1, 1, 1);
  at::Tensor s = per_sample(scale);
  at::Tensor c = per_sample(at::cos(angle)) * s, sn = per_sample(at::sin(angle)) * s;
  at::Tensor o = offset.reshape({-1, 2, 1, 1});
  return at::cat({c * x - sn * y + o.narrow(1, 0, 1), sn * x + c * y + o.narrow(1, 1, 1)}, 1);
}

at::Tensor draw_seeds(int64_t batch, at::Generator& gen, const at::TensorOptions& options) {
  return at::randint(0, 1 << 30, {batch}, gen, at::kInt).to(options.device());
}

at::Tensor cell_random(const at::Tensor& ix, const at::Tensor& iy, const at::Tensor& seed,
                       int64_t salt) {
  at::Tensor h = hash_cell(ix, iy, seed, salt);
  return at::bitwise_and(h, 0xFFFFFF).to(at::kFloat) * (1.0 / 16777216.0);
}

Cellular cellular(const at::Tensor& coords, const at::Tensor& seed, double jitter) {
  at::Tensor u = coords.narrow(1, 0, 1), v = coords.narrow(1, 1, 1);
  at::Tensor fu = at::floor(u), fv = at::floor(v);
  at::Tensor iu = fu.to(at::kInt), iv = fv.to(at::kInt);
  at::Tensor s = seed_view(seed) * 1274126177;
  // This loop is the hot spot of several materials: the terms that depend on one offset only
  // are computed once, and the 9 candidates share them. A candidate's point is
  // (cell + 0.5 + jitter * (bits / 1024 - 0.5)) and we need its offset from the pixel.
  const double scale = jitter / 1024.0;
  at::Tensor hx[3], hy[3], ox[3], oy[3];
  for (int k = 0; k < 3; ++k) {
    hx[k] = (iu + (k - 1)) * 374761393;
    hy[k] = at::bitwise_xor((iv + (k - 1)) * 668265261, s);
    ox[k] = fu - u + (k - 0.5 - 0.5 * jitter);
    oy[k] = fv - v + (k - 0.5 - 0.5 * jitter);
  }
  // The nearest point's id rides in the low 10 mantissa bits of its squared distance (a
  // relative change below 1e-4), so min/max carry it along without any select: positive
  // floats order like their bit patterns.
  constexpr int64_t kLowBits = 1023;
  at::Tensor f1 = at::full_like(u, 1e6), f2 = at::full_like(u, 1e6);
  for (int dy = 0; dy < 3; ++dy) {
    for (int dx = 0; dx < 3; ++dx) {
      at::Tensor h = at::bitwise_xor(hx[dx], hy[dy]);
      h = at::bitwise_xor(h, at::bitwise_right_shift(h, 15)).mul_(739589141);
      h = at::bitwise_xor(h, at::bitwise_right_shift(h, 13));
      at::Tensor bx = at::bitwise_and(at::bitwise_right_shift(h, 10), kLowBits).to(at::kFloat);
      at::Tensor by = at::bitwise_and(at::bitwise_right_shift(h, 20), kLowBits).to(at::kFloat);
      at::Tensor px = at::add(ox[dx], bx, scale), py = at::add(oy[dy], by, scale);
      at::Tensor d = at::addcmul(px * px + 1e-6, py, py).view(at::kInt);
      d = at::bitwise_or(d.bitwise_and_(~kLowBits), at::bitwise_and(h, kLowBits)).view(at::kFloat);
      f2 = at::minimum(f2, at::maximum(f1, d));
      f1 = at::minimum(f1, d);
    }
  }
  at::Tensor id = at::bitwise_and(f1.view(at::kInt), kLowBits).to(at::kFloat) * (1.0 / 1024.0);
  return {f1.sqrt(), f2.sqrt(), id};
}

at::Tensor bumps(const Cellular& cells, double radius) {
  at::Tensor d = cells.f1 * (1.0 / radius);
  return (1.0 - d * d).clamp_min(0.0).sqrt();
}

TileGrid tile_grid(const at::Tensor& coords, const at::Tensor& aspect, const at::Tensor& row_offset,
                   const at::Tensor& seed) {
  at::Tensor a = per_sample(aspect);
  at::Tensor v = coords.narrow(1, 1, 1);
  at::Tensor row = at::floor(v);
  at::Tensor u = coords.narrow(1, 0, 1) / a + row * per_sample(row_offset);
  at::Tensor col = at::floor(u);
  at::Tensor lu = u - col, lv = v - row;
  at::Tensor edge = at::minimum(at::minimum(lu, 1.0 - lu) * a, at::minimum(lv, 1.0 - lv));
  at::Tensor ic = col.to(at::kInt), ir = row.to(at::kInt), s = seed_view(seed);
  return {edge, cell_random(ic, ir, s, 1), cell_random(ic, ir, s, 2), at::cat({lu, lv}, 1)};
}

Weave weave(const at::Tensor& coords, WeavePattern pattern, double gap, const at::Tensor& seed) {
  if (!(gap >= 0 && gap <= 0.8))
    throw Error(ErrorCode::kInvalidArgument, "weave: gap not in [0, 0.8]");
  at::Tensor u = coords.narrow(1, 0, 1), v = coords.narrow(1, 1, 1);
  at::Tensor i = at::floor(u), j = at::floor(v);
  at::Tensor fu = u - i, fv = v - j;
  at::Tensor up;  // warp on top of weft at crossing (i, j)
  switch (pattern) {
    case WeavePattern::kPlain:
      up = at::remainder(i + j, 2.0) < 0.5;
      break;
    case WeavePattern::kTwill:
      up = at::remainder(i + j, 4.0) < 1.5;
      break;
    case WeavePattern::kBasket:
      up = at::remainder(at::floor(i * 0.5) + at::floor(j * 0.5), 2.0) < 0.5;
      break;
    case WeavePattern::kSatin:
      up = at::remainder(i * 2.0 - j, 5.0) > 0.5;
      break;
  }
  // Round thread cross-sections, narrowed by the gap, bulging between crossings.
  const double k = 1.0 / (1.0 - gap);
  auto profile = [k](const at::Tensor& f) {
    at::Tensor t = (f * 2.0 - 1.0) * k;
    return (1.0 - t * t).clamp_min(0.0).sqrt();
  };
  at::Tensor lower = 1.0 - up.to(at::kFloat) * 0.55;  // weft height factor: 0.45 under warp
  at::Tensor warp_h = profile(fu) * (0.75 + 0.25 * at::sin(fv * M_PI)) * (1.45 - lower);
  at::Tensor weft_h = profile(fv) * (0.75 + 0.25 * at::sin(fu * M_PI)) * lower;
  at::Tensor warp = (warp_h >= weft_h).to(at::kFloat);
  at::Tensor s = seed_view(seed);
  at::Tensor zero = at::zeros_like(i, at::kInt);
  at::Tensor warp_id = cell_random(i.to(at::kInt), zero, s, 3);
  at::Tensor weft_id = cell_random(zero, j.to(at::kInt), s, 4);
  return {at::maximum(warp_h, weft_h), warp, at::lerp(weft_id, warp_id, warp),
          at::lerp(u, v, warp)};
}

at::Tensor ring_distance(const at::Tensor& coords, const at::Tensor& centre,
                         const at::Tensor& depth, const at::Tensor& tilt, const at::Tensor& warp) {
  at::Tensor y = coords.narrow(1, 1, 1) - per_sample(centre);
  at::Tensor d = per_sample(depth) + per_sample(tilt) * coords.narrow(1, 0, 1);
  at::Tensor r = (y * y + d * d).sqrt();
  return warp.defined() ? r + warp : r;
}

at::Tensor scratches(const FieldShape& shape, const ScratchOptions& opt, at::Generator& gen) {
  if (opt.count < 0 || !(opt.min_length > 0) || !(opt.max_length >= opt.min_length) ||
      !(opt.thickness >= 1)) {
    throw Error(ErrorCode::kInvalidArgument, "scratches: invalid options");
  }
  const int64_t B = shape.batch, H = shape.height, W = shape.width;
  at::Tensor r = at::rand({B, std::max(opt.count, 1), 5}, gen, at::kDouble);
  auto acc = r.accessor<double, 3>();
  at::Tensor out = at::zeros({B, 1, H, W}, at::kByte);
  constexpr int kShift = 4;  // sub-pixel bits of cv::line's fixed-point endpoints
  constexpr double kScale = 1 << kShift;
  for (int64_t b = 0; b < B; ++b) {
    cv::Mat mask(int(H), int(W), CV_8U, out[b].data_ptr<uint8_t>());
    for (int s = 0; s < opt.count; ++s) {
      const double cx = acc[b][s][0] * W, cy = acc[b][s][1] * H;
      const double len = (opt.min_length + (opt.max_length - opt.min_length) * acc[b][s][2]) * W;
      const double ang = opt.direction + (acc[b][s][3] - 0.5) * opt.spread;
      const double dx = 0.5 * len * std::cos(ang), dy = -0.5 * len * std::sin(ang);
      const cv::Point p0(int((cx - dx) * kScale), int((cy - dy) * kScale));
      const cv::Point p1(int((cx + dx) * kScale), int((cy + dy) * kScale));
      cv::line(mask, p0, p1, cv::Scalar(100 + 155 * acc[b][s][4]), int(opt.thickness), cv::LINE_AA,
               kShift);
    }
  }
  return out.to(shape.options.dtype(at::kFloat)) * (1.0 / 255.0);
}

at::Tensor height_to_normal(const at::Tensor& height, const at::Tensor& strength) {
  const int64_t H = height.size(2), W = height.size(3);
  at::Tensor p = at::replication_pad2d(height, {1, 1, 1, 1});
  at::Tensor s = per_sample(strength).to(height.options());
  // Slopes in plane units: texels are 2/W wide and 2/H high; rows run downwards (-y).
  at::Tensor sx =
      (p.narrow(2, 1, H).narrow(3, 2, W) - p.narrow(2, 1, H).narrow(3, 0, W)) * (s * (W / 4.0));
  at::Tensor sy =
      (p.narrow(2, 0, H).narrow(3, 1, W) - p.narrow(2, 2, H).narrow(3, 1, W)) * (s * (H / 4.0));
  at::Tensor inv = (sx * sx + sy * sy + 1.0).rsqrt();
  // Plain ops (no out= variants), so autograd can differentiate it (normal_oracle.h fits
  // heights through it).
  return at::cat({-(sx * inv), -(sy * inv), inv}, 1);
}

at::Tensor height_to_normal(const at::Tensor& height, double strength) {
  return height_to_normal(height, at::full({height.size(0)}, strength, height.options()));
}

}  // namespace flashmat::noise
