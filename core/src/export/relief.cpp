// Height, ambient occlusion and seamless tiling; see relief.h for the methods.
#include "flashmat/export/relief.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>

#include "flashmat/base/capture_geometry.h"  // kPi
#include "flashmat/base/error.h"
#include "metal_rough.h"

namespace flashmat {
namespace {

constexpr double kTwoPi = 2 * kPi;
constexpr float kMinNormalZ = 0.1f;  // steeper than ~84 degrees is treated as 84 degrees

void require(bool ok, const char* what) {
  if (!ok) throw Error(ErrorCode::kInvalidArgument, what);
}

double smoothstep(double e0, double e1, double x) {
  double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
  return t * t * (3 - 2 * t);
}

// `m` rolled by (dx, dy) texels with wrap-around: out(y, x) = m((y - dy) mod H, (x - dx) mod W).
cv::Mat roll(const cv::Mat& m, int dx, int dy) {
  cv::Mat out(m.size(), m.type());
  const int w = m.cols, h = m.rows;
  dx = ((dx % w) + w) % w;
  dy = ((dy % h) + h) % h;
  for (int y = 0; y < h; ++y) {
    const int sy = (y - dy + h) % h;
    const uchar* src = m.ptr(sy);
    uchar* dst = out.ptr(y);
    const size_t px = m.elemSize();
    // Two contiguous runs per row.
    std::copy(src + (w - dx) * px, src + w * px, dst);
    std::copy(src, src + (w - dx) * px, dst + dx * px);
  }
  return out;
}

// Cross-fade with the copy rolled so that texels `cut` and `cut - 1` meet at the edges, along
// one axis, weight 1 at that axis' edges.
cv::Mat blend_rolled(const cv::Mat& m, bool along_x, int cut) {
  const int n = along_x ? m.cols : m.rows;
  // roll(m, d) puts m(n - d) at index 0: d = n - cut.
  cv::Mat rolled = along_x ? roll(m, n - cut, 0) : roll(m, 0, n - cut);
  std::vector<float> weight(n);
  for (int i = 0; i < n; ++i) {
    const double t = std::abs(2.0 * (i + 0.5) / n - 1.0);  // 0 at the centre, 1 - 1/n at edges
    weight[i] = float(smoothstep(0.4, 1.0 - 1.0 / n, t));
  }
  cv::Mat out(m.size(), m.type());
  const int c = m.channels();
  for (int y = 0; y < m.rows; ++y) {
    const float* a = m.ptr<float>(y);
    const float* b = rolled.ptr<float>(y);
    float* o = out.ptr<float>(y);
    for (int x = 0; x < m.cols; ++x) {
      const float w = weight[along_x ? x : y];
      for (int k = 0; k < c; ++k) o[x * c + k] = a[x * c + k] * (1 - w) + b[x * c + k] * w;
    }
  }
  return out;
}

// Mean absolute step between column (or row) i - 1 and i, for i in [0, n): index 0 unused.
std::vector<double> steps_along(const cv::Mat& m, bool along_x) {
  const int n = along_x ? m.cols : m.rows, c = m.channels();
  std::vector<double> step(n, 0.0);
  for (int y = 0; y < m.rows; ++y) {
    const float* row = m.ptr<float>(y);
    const float* above = y > 0 ? m.ptr<float>(y - 1) : nullptr;
    for (int x = 0; x < m.cols; ++x)
      for (int k = 0; k < c; ++k) {
        if (along_x && x > 0) step[x] += std::abs(row[x * c + k] - row[(x - 1) * c + k]);
        if (!along_x && above) step[y] += std::abs(row[x * c + k] - above[x * c + k]);
      }
  }
  return step;
}

void require_tileable(const cv::Mat& map) {
  require(map.depth() == CV_32F && map.channels() >= 1 && map.channels() <= 4 && map.rows >= 8 &&
              map.cols >= 8,
          "make_tileable: map must be CV_32F with 1-4 channels, at least 8x8");
}

std::vector<uint8_t> encode(const cv::Mat& m) {
  std::vector<uint8_t> out;
  if (!cv::imencode(".png", m, out)) throw std::runtime_error("PNG encoding failed");
  return out;
}

// Slopes per texel of unit normals, in plane units: p along +x (columns), q along +row (down
// the image, i.e. -y).
void slopes_of(const cv::Mat& normals, cv::Mat& p, cv::Mat& q) {
  const int w = normals.cols, h = normals.rows;
  p.create(h, w, CV_32F);
  q.create(h, w, CV_32F);
  for (int y = 0; y < h; ++y) {
    const cv::Vec3f* n = normals.ptr<cv::Vec3f>(y);
    float* py = p.ptr<float>(y);
    float* qy = q.ptr<float>(y);
    for (int x = 0; x < w; ++x) {
      const float nz = std::max(n[x][2], kMinNormalZ);
      py[x] = -n[x][0] / nz * (2.0f / w);
      qy[x] = n[x][1] / nz * (2.0f / h);
    }
  }
}

// Frankot-Chellappa on the slopes' even mirror extension to 2W x 2H, by two complex DFTs of
// that size; any W and H. Not mean-free. The Nyquist row and column (kx = W, ky = H) are left
// out: a derivative there is undefined, and cv::idft's real output would turn the row into a
// (-1)^y stripe pattern. The cosine-transform path has no such terms, so both agree.
cv::Mat integrate_by_mirrored_dft(const cv::Mat& p, const cv::Mat& q) {
  const int w = p.cols, h = p.rows, w2 = 2 * w, h2 = 2 * h;
  // Even mirror extension of the height: p flips sign in x-mirrored copies, q in y-mirrored.
  cv::Mat p2(h2, w2, CV_32F), q2(h2, w2, CV_32F);
  for (int y = 0; y < h2; ++y)
    for (int x = 0; x < w2; ++x) {
      const bool mx = x >= w, my = y >= h;
      const int sx = mx ? w2 - 1 - x : x, sy = my ? h2 - 1 - y : y;
      p2.at<float>(y, x) = (mx ? -1.f : 1.f) * p.at<float>(sy, sx);
      q2.at<float>(y, x) = (my ? -1.f : 1.f) * q.at<float>(sy, sx);
    }
  cv::Mat fp, fq;
  cv::dft(p2, fp, cv::DFT_COMPLEX_OUTPUT);
  cv::dft(q2, fq, cv::DFT_COMPLEX_OUTPUT);
  cv::Mat fz(h2, w2, CV_32FC2);
  for (int ky = 0; ky < h2; ++ky) {
    const double wy = kTwoPi * (ky < h2 / 2 ? ky : ky - h2) / h2;
    for (int kx = 0; kx < w2; ++kx) {
      const double wx = kTwoPi * (kx < w2 / 2 ? kx : kx - w2) / w2;
      const double d = wx * wx + wy * wy;
      const cv::Vec2f a = fp.at<cv::Vec2f>(ky, kx), b = fq.at<cv::Vec2f>(ky, kx);
      // P = j wx Z, Q = j wy Z  =>  least squares Z = -j (wx P + wy Q) / (wx^2 + wy^2).
      const double re = wx * a[0] + wy * b[0], im = wx * a[1] + wy * b[1];
      const bool nyquist = kx == w || ky == h;
      fz.at<cv::Vec2f>(ky, kx) =
          d > 0 && !nyquist ? cv::Vec2f(float(im / d), float(-re / d)) : cv::Vec2f(0, 0);
    }
  }
  cv::Mat z2;
  cv::idft(fz, z2, cv::DFT_REAL_OUTPUT | cv::DFT_SCALE);
  return z2(cv::Rect(0, 0, w, h)).clone();
}

// The orthonormal 2-D DCT-II of `m` (even sides; overwritten), or with DCT_INVERSE its inverse,
// transposed, in the memory of `storage` (another buffer of as many elements). Two row passes
// with a transpose between, because cv::dct's own column pass is strided and slow; into memory
// already touched, because a fresh buffer's page faults cost about as much as a row pass.
cv::Mat dct_transposed(cv::Mat& m, cv::Mat& storage, int flags = 0) {
  cv::dct(m, m, cv::DCT_ROWS | flags);
  cv::Mat t = storage.reshape(1, m.cols);
  cv::transpose(m, t);  // t has the transpose's shape already: no new buffer
  cv::dct(t, t, cv::DCT_ROWS | flags);
  return t;
}

// What integrate_by_mirrored_dft gives, by W x H real transforms (even W and H). The extension
// is half-sample symmetric, so its DFT along an axis is a phase times a DCT-II where it is even
// and -j times that phase times a DST-II where it is odd (p along x, q along y). The phases
// cancel in the solve, which leaves, for kx < W and ky < H (wx = pi kx / W, wy = pi ky / H),
//   DCT(z) = -(wx DST_x DCT_y(p) + wy DCT_x DST_y(q)) / (wx^2 + wy^2).
// A DST-II is the DCT-II of the input with every other sign flipped, read at the reversed
// index: DST(f)(k) = DCT((-1)^x f)(N - k) for 0 < k < N, in the orthonormal scale too.
// p and q are overwritten. Not mean-free.
cv::Mat integrate_by_dct(cv::Mat& p, cv::Mat& q) {
  const int w = p.cols, h = p.rows;
  for (int y = 0; y < h; ++y) {
    float* py = p.ptr<float>(y);
    for (int x = 1; x < w; x += 2) py[x] = -py[x];
    if (y % 2) q.row(y) *= -1;
  }
  // Three buffers in turn: sp is in spare, sq in p, sz in q, and z then in spare. Spectra are
  // transposed, (kx, ky).
  cv::Mat spare(h, w, CV_32F);
  const cv::Mat sp = dct_transposed(p, spare), sq = dct_transposed(q, p);
  cv::Mat sz = q.reshape(1, w);
  for (int kx = 0; kx < w; ++kx) {
    const double wx = kTwoPi * kx / (2 * w);
    const float* dst_x = sp.ptr<float>(kx > 0 ? w - kx : 0);  // DST_x DCT_y(p)(kx, ky) at [ky]
    const float* dst_y = sq.ptr<float>(kx);                   // DCT_x DST_y(q)(kx, ky) at [h - ky]
    float* out = sz.ptr<float>(kx);
    for (int ky = 0; ky < h; ++ky) {
      const double wy = kTwoPi * ky / (2 * h), d = wx * wx + wy * wy;
      const double a = kx > 0 ? dst_x[ky] : 0.0, b = ky > 0 ? dst_y[h - ky] : 0.0;
      out[ky] = d > 0 ? float(-(wx * a + wy * b) / d) : 0.f;
    }
  }
  return dct_transposed(sz, spare, cv::DCT_INVERSE);
}

}  // namespace

cv::Mat height_from_normals(const cv::Mat& normals) {
  require(normals.type() == CV_32FC3 && normals.rows >= 2 && normals.cols >= 2,
          "height_from_normals: normals must be CV_32FC3, at least 2x2");
  cv::Mat p, q;
  slopes_of(normals, p, q);
  // cv::dct takes even lengths only.
  cv::Mat z = normals.cols % 2 == 0 && normals.rows % 2 == 0 ? integrate_by_dct(p, q)
                                                             : integrate_by_mirrored_dft(p, q);
  z -= cv::mean(z)[0];
  return z;
}

cv::Mat ambient_occlusion(const cv::Mat& height, double texel_size, const AoOptions& o) {
  require(height.type() == CV_32FC1 && !height.empty(), "ambient_occlusion: height must be CV_32FC1");
  require(texel_size > 0, "ambient_occlusion: texel_size must be positive");
  require(o.radius_texels >= 1 && o.radius_texels <= 256, "ambient_occlusion: radius_texels not in [1, 256]");
  require(o.directions >= 4 && o.directions <= 64, "ambient_occlusion: directions not in [4, 64]");
  const int w = height.cols, h = height.rows;
  // Each direction's samples as texel offsets, dense near the texel and sparser further out.
  struct Sample {
    int dx, dy;
    float inv_dist;  // 1 / plane-unit distance
  };
  std::vector<std::vector<Sample>> dirs(size_t(o.directions));
  for (int d = 0; d < o.directions; ++d) {
    // In float, rounding halves up, as texel + direction * step was rounded per texel.
    const float cx = float(std::cos(kTwoPi * d / o.directions));
    const float cy = float(std::sin(kTwoPi * d / o.directions));
    for (int s = 1; s <= o.radius_texels; s += std::max(1, s / 4))
      dirs[size_t(d)].push_back({int(std::floor(cx * float(s) + 0.5f)),
                                 int(std::floor(cy * float(s) + 0.5f)),
                                 float(1.0 / (s * texel_size))});
  }
  cv::Mat ao(h, w, CV_32F);
  // Per row and direction, the steepest rise seen (as a slope, which orders like the elevation's
  // sine) over the direction's samples; edges clamp. Rows are independent.
  cv::parallel_for_(cv::Range(0, h), [&](const cv::Range& rows) {
    std::vector<float> steepest(static_cast<size_t>(w)), hidden(static_cast<size_t>(w));
    for (int y = rows.start; y < rows.end; ++y) {
      const float* h0 = height.ptr<float>(y);
      std::fill(hidden.begin(), hidden.end(), 0.0f);
      for (const auto& samples : dirs) {
        std::fill(steepest.begin(), steepest.end(), 0.0f);
        for (const Sample& s : samples) {
          const float* other = height.ptr<float>(std::clamp(y + s.dy, 0, h - 1));
          const int lo = std::clamp(-s.dx, 0, w), hi = std::clamp(w - s.dx, lo, w);
          for (int x = 0; x < lo; ++x)
            steepest[size_t(x)] = std::max(steepest[size_t(x)], (other[0] - h0[x]) * s.inv_dist);
          float* t = steepest.data();
          const float* ahead = other + s.dx;
          for (int x = lo; x < hi; ++x) t[x] = std::max(t[x], (ahead[x] - h0[x]) * s.inv_dist);
          for (int x = hi; x < w; ++x)
            steepest[size_t(x)] = std::max(steepest[size_t(x)], (other[w - 1] - h0[x]) * s.inv_dist);
        }
        // A horizon at elevation e hides sin(e) (cosine-weighted); sin = t / sqrt(1 + t^2).
        for (int x = 0; x < w; ++x) {
          const float t = steepest[size_t(x)];
          hidden[size_t(x)] += t / std::sqrt(1.0f + t * t);
        }
      }
      float* out = ao.ptr<float>(y);
      for (int x = 0; x < w; ++x) out[x] = 1.0f - hidden[size_t(x)] / float(dirs.size());
    }
  });
  return ao;
}

TileCut choose_tile_cut(const std::vector<cv::Mat>& maps) {
  require(!maps.empty(), "choose_tile_cut: no maps");
  for (const auto& m : maps) {
    require_tileable(m);
    require(m.size() == maps[0].size(), "choose_tile_cut: the maps differ in size");
  }
  auto best = [&](bool along_x) {
    const int n = along_x ? maps[0].cols : maps[0].rows;
    std::vector<double> cost(n, 0.0);
    for (const auto& m : maps) {
      std::vector<double> step = steps_along(m, along_x);
      double mean = 0;
      for (int i = 1; i < n; ++i) mean += step[i];
      mean /= n - 1;
      if (mean <= 0) continue;  // a constant map has no preference
      for (int i = 1; i < n; ++i) cost[i] += step[i] / mean;
    }
    int at = n / 2;
    for (int i = n / 4; i <= 3 * n / 4; ++i)
      if (cost[i] < cost[at]) at = i;
    return at;
  };
  return {best(true), best(false)};
}

cv::Mat make_tileable(const cv::Mat& map, bool renormalise, const TileCut& cut) {
  require_tileable(map);
  require(cut.x > 0 && cut.x < map.cols && cut.y > 0 && cut.y < map.rows,
          "make_tileable: the cut is outside the map");
  cv::Mat out = blend_rolled(blend_rolled(map, true, cut.x), false, cut.y);
  if (renormalise) {
    require(map.channels() == 3, "make_tileable: only 3-channel maps hold normals");
    for (int y = 0; y < out.rows; ++y)
      for (int x = 0; x < out.cols; ++x) {
        cv::Vec3f& e = out.at<cv::Vec3f>(y, x);
        cv::Vec3f n(e[0] * 2 - 1, e[1] * 2 - 1, e[2] * 2 - 1);
        const float len = float(cv::norm(n));
        n = len > 1e-6f ? n / len : cv::Vec3f(0, 0, 1);
        e = cv::Vec3f((n[0] + 1) / 2, (n[1] + 1) / 2, (n[2] + 1) / 2);
      }
  }
  return out;
}

cv::Mat make_tileable(const cv::Mat& map, bool renormalise) {
  require_tileable(map);
  return make_tileable(map, renormalise, choose_tile_cut({map}));
}

void make_planes_tileable(float* planes, int width, int height,
                          const std::vector<PlaneGroup>& groups) {
  require(planes && width >= 8 && height >= 8 && !groups.empty(),
          "make_planes_tileable: bad planes");
  const size_t n = size_t(width) * height;
  std::vector<std::vector<cv::Mat>> channels(groups.size());
  std::vector<cv::Mat> maps;
  for (size_t g = 0; g < groups.size(); ++g) {
    require(groups[g].first >= 0 && groups[g].count >= 1 && groups[g].count <= 4,
            "make_planes_tileable: bad group");
    for (int c = 0; c < groups[g].count; ++c)
      channels[g].push_back(cv::Mat(height, width, CV_32F, planes + (groups[g].first + c) * n));
    cv::Mat merged;
    cv::merge(channels[g], merged);
    maps.push_back(merged);
  }
  const TileCut cut = choose_tile_cut(maps);
  for (size_t g = 0; g < groups.size(); ++g) {
    std::vector<cv::Mat> out;
    cv::split(make_tileable(maps[g], groups[g].normals, cut), out);
    for (size_t c = 0; c < out.size(); ++c) out[c].copyTo(channels[g][c]);  // writes to `planes`
  }
}

void make_svbrdf_planes_tileable(float* planes, int width, int height) {
  make_planes_tileable(planes, width, height,
                       {{0, 3, true}, {3, 3, false}, {6, 1, false}, {7, 3, false}});
}

double seam_ratio(const cv::Mat& map) {
  require(map.depth() == CV_32F && map.rows >= 2 && map.cols >= 2, "seam_ratio: map must be CV_32F");
  const int w = map.cols, h = map.rows, c = map.channels();
  double wrap = 0, step = 0;
  long wraps = 0, steps = 0;
  for (int y = 0; y < h; ++y) {
    const float* row = map.ptr<float>(y);
    for (int k = 0; k < c; ++k) {
      wrap += std::abs(row[k] - row[(w - 1) * c + k]);
      ++wraps;
      for (int x = 0; x + 1 < w; ++x, ++steps) step += std::abs(row[(x + 1) * c + k] - row[x * c + k]);
    }
  }
  const float* top = map.ptr<float>(0);
  const float* bottom = map.ptr<float>(h - 1);
  for (int i = 0; i < w * c; ++i, ++wraps) wrap += std::abs(top[i] - bottom[i]);
  for (int y = 0; y + 1 < h; ++y) {
    const float* a = map.ptr<float>(y);
    const float* b = map.ptr<float>(y + 1);
    for (int i = 0; i < w * c; ++i, ++steps) step += std::abs(b[i] - a[i]);
  }
  const double mean_step = step / steps;
  return mean_step > 0 ? (wrap / wraps) / mean_step : (wrap > 0 ? INFINITY : 1.0);
}

cv::Mat decode_normal_png(const std::vector<uint8_t>& png) {
  cv::Mat m = png.empty() ? cv::Mat() : cv::imdecode(png, cv::IMREAD_UNCHANGED);
  if (m.empty() || (m.channels() != 3 && m.channels() != 4))
    throw Error(ErrorCode::kCorruptImage, "the normal map does not decode as an RGB PNG");
  if (m.channels() == 4) cv::cvtColor(m, m, cv::COLOR_BGRA2BGR);
  cv::cvtColor(m, m, cv::COLOR_BGR2RGB);
  cv::Mat f;
  m.convertTo(f, CV_32F, m.depth() == CV_16U ? 1.0 / 65535 : 1.0 / 255);
  return unit_normals(f);
}

cv::Mat unit_normals(const cv::Mat& encoded) {
  require(encoded.type() == CV_32FC3, "unit_normals: encoded normals must be CV_32FC3");
  cv::Mat n(encoded.size(), CV_32FC3);
  for (int y = 0; y < n.rows; ++y)
    for (int x = 0; x < n.cols; ++x) {
      const cv::Vec3f e = encoded.at<cv::Vec3f>(y, x);
      const cv::Vec3f v(e[0] * 2 - 1, e[1] * 2 - 1, e[2] * 2 - 1);
      const float len = float(cv::norm(v));
      n.at<cv::Vec3f>(y, x) = len > 0.01f ? v / len : cv::Vec3f(0, 0, 1);  // mid-grey: no direction
    }
  return n;
}

namespace {

std::vector<uint8_t> encode_ao(const cv::Mat& z, const AoOptions& options) {
  cv::Mat q;
  ambient_occlusion(z, 2.0 / z.cols, options).convertTo(q, CV_8U, 255.0);
  return encode(q);
}

}  // namespace

HeightPng encode_height_png(const cv::Mat& z) {
  require(z.type() == CV_32FC1 && !z.empty(), "encode_height_png: height must be CV_32FC1");
  double lo = 0, hi = 0;
  cv::minMaxLoc(z, &lo, &hi);
  cv::Mat q;
  z.convertTo(q, CV_16U, hi > lo ? 65535.0 / (hi - lo) : 0.0, hi > lo ? -lo * 65535.0 / (hi - lo) : 0.0);
  char range[64];
  std::snprintf(range, sizeof range, "%.9g %.9g", lo, hi);
  return {export_detail::with_chunk(encode(q), "tEXt", std::string("flashmat:height-range") + '\0' + range), lo, hi};
}

HeightPng height_png(const std::vector<uint8_t>& normal_png) {
  return encode_height_png(height_from_normals(decode_normal_png(normal_png)));
}

std::vector<uint8_t> ambient_occlusion_png(const std::vector<uint8_t>& normal_png,
                                           const AoOptions& options) {
  return encode_ao(height_from_normals(decode_normal_png(normal_png)), options);
}

ReliefPngs relief_pngs(const std::vector<uint8_t>& normal_png, const AoOptions& options) {
  const cv::Mat z = height_from_normals(decode_normal_png(normal_png));
  return {encode_height_png(z), encode_ao(z, options)};
}

}  // namespace flashmat
