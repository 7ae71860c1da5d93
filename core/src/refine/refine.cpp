// Capture-time refinement; see refine.h for the method.
#include "flashmat/refine/refine.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <vector>

#include "flashmat/base/capture_geometry.h"  // kMaxFlashOffset
#include "flashmat/base/error.h"
#include "flashmat/base/refine_budget.h"
#include "flashmat/maps/map_io.h"  // luminance
#include "flashmat/render/render.h"
#include "gaussian.h"

namespace flashmat {
namespace {

constexpr double kLogFloor = 1e-3;  // keeps logs of black pixels finite
constexpr double kDielectricSpecular = 0.04;
constexpr double kRingWidth = 2.0 / 64;  // plane units: 4 px at 256

// Distance of every texel centre (render.h plane_positions) to (cx, cy), in plane units: [H*W].
at::Tensor radius_from(int64_t h, int64_t w, double cx, double cy) {
  const at::Tensor p = plane_positions(h, w, at::kFloat);
  return ((p.select(1, 0) - cx).square() + (p.select(1, 1) - cy).square()).sqrt().flatten();
}

// Weighted means of `values` [H*W] over rings of kRingWidth around the centre, with the
// weight in each ring; rings with under kMinRingWeight of weight are not used (weight 0).
constexpr double kMinRingWeight = 10;
struct Rings {
  at::Tensor means, weights;  // [R] double
};
Rings ring_means(const at::Tensor& values, const at::Tensor& weight, const at::Tensor& radius,
                 double min_weight = kMinRingWeight) {
  at::Tensor bins = (radius / kRingWidth).floor().to(at::kLong);
  at::Tensor w = weight.flatten().to(at::kDouble);
  at::Tensor count = at::bincount(bins, w);
  at::Tensor sum = at::bincount(bins, w * values.flatten().to(at::kDouble));
  at::Tensor used = count >= min_weight;
  return {at::where(used, sum / count.clamp_min(1e-9), at::zeros_like(sum)),
          at::where(used, count, at::zeros_like(count))};
}

// How much the diffuse [1,3,H,W] changes with the distance to the highlight centre: the
// weighted variance of its mean log luminance over the rings. Texture averages out over a
// ring; a diffuse that still holds part of the lobe (or a hole under it) does not.
double radial_variance(const at::Tensor& diffuse, const at::Tensor& mask,
                       const at::Tensor& radius) {
  const Rings r = ring_means(luminance(diffuse).clamp_min(kLogFloor).log(), mask, radius);
  const double total = r.weights.sum().item<double>();
  if ((r.weights > 0).sum().item<int64_t>() < 3) return 0;
  const double mean = (r.means * r.weights).sum().item<double>() / total;
  return ((r.means - mean).square() * r.weights).sum().item<double>() / total;
}

// The luminance gain per ring that gives `from` [1,3,H,W] the ring means of `to` (known where
// `mask` is 1), as a map [1,1,H,W]. Rings where `to` is unknown (a clipped core) take the
// nearest known ring's level; rings beyond kOuterRadius, where no highlight reaches, keep
// `from` as it is (gain 1).
constexpr double kOuterRadius = 0.6;
constexpr double kMaxGain = 30;
at::Tensor radial_gain(const at::Tensor& from, const at::Tensor& to, const at::Tensor& mask,
                       const at::Tensor& radius) {
  const int64_t h = from.size(2), w = from.size(3);
  const Rings want = ring_means(luminance(to), mask, radius);
  const Rings have = ring_means(luminance(from), at::ones_like(mask), radius,
                                /*min_weight=*/1);
  const int64_t n = have.means.size(0);
  auto wm = want.means.accessor<double, 1>();
  auto ww = want.weights.accessor<double, 1>();
  auto hm = have.means.accessor<double, 1>();
  std::vector<double> level(size_t(n), std::nan(""));
  for (int64_t k = 0, last = -1; k < n; ++k) {  // outwards: the nearest known ring inside
    if (k < ww.size(0) && ww[k] > 0) last = k;
    if (last >= 0) level[size_t(k)] = wm[last];
  }
  for (int64_t k = std::min<int64_t>(n, ww.size(0)) - 1, next = -1; k >= 0; --k) {
    if (ww[k] > 0) next = k;
    if (std::isnan(level[size_t(k)]) && next >= 0)
      level[size_t(k)] = wm[next];  // the clipped core: from the first known ring outside
  }
  std::vector<double> gain(size_t(n), 0.0);
  for (int64_t k = 0; k < n; ++k) {
    const bool outer = (k + 0.5) * kRingWidth >= kOuterRadius;
    if (!outer && !std::isnan(level[size_t(k)]) && hm[k] > 0)
      gain[size_t(k)] = std::log(std::clamp(level[size_t(k)] / hm[k], 1.0 / kMaxGain, kMaxGain));
  }
  at::Tensor table = at::tensor(gain, at::kDouble).to(at::kFloat);
  // Linear between ring centres.
  at::Tensor pos = (radius / kRingWidth - 0.5).clamp(0, double(n - 1));
  at::Tensor lo = pos.floor().to(at::kLong), hi = (lo + 1).clamp_max(n - 1);
  at::Tensor t = pos - lo.to(at::kFloat);
  at::Tensor g = table.index_select(0, lo) * (1 - t) + table.index_select(0, hi) * t;
  return g.exp().view({1, 1, h, w});
}

// Diffuse luminance in the disk under the highlight (radius kHoleRadius) over the ring
// around it (kHoleRadius to 2 kHoleRadius). Centred on the highlight, not on the photo as
// eval.h's gloss check is, because it judges the network's read of this very photo.
constexpr double kHoleRadius = 0.3;
double centre_over_ring(const at::Tensor& diffuse, const at::Tensor& radius) {
  at::Tensor l = luminance(diffuse).flatten();
  at::Tensor centre = radius < kHoleRadius, ring = (radius >= kHoleRadius) & (radius < 2 * kHoleRadius);
  const double c = l.index({centre}).mean().item<double>();
  const double r = l.index({ring}).mean().item<double>();
  return r > 0 ? c / r : 1.0;
}

// The highlight's centre in plane units from the photo [1,3,H,W], or the lens axis (0, 0)
// when the photo has no clear highlight: the brightest point of the blurred luminance over
// the diffuse falloff, within `reach` of the centre.
std::array<double, 2> highlight_centre(const at::Tensor& photo, double reach) {
  const int64_t h = photo.size(2), w = photo.size(3);
  const Svbrdf white = constant_svbrdf(1, h, w, 1.0, 1.0, 0.0);
  at::Tensor falloff = luminance(render_flash(white)).clamp_min(1e-6);
  at::Tensor l = detail::gaussian_blur(luminance(photo), std::max(1.0, w / 128.0)) / falloff;
  const at::Tensor pos = plane_positions(h, w, at::kFloat);
  const at::Tensor x = pos.narrow(1, 0, 1), y = pos.narrow(1, 1, 1);
  at::Tensor inside = (x.square() + y.square()).sqrt() <= reach;
  at::Tensor masked = at::where(inside, l, at::zeros_like(l));
  const double peak = masked.max().item<double>();
  const double median = l.index({inside}).median().item<double>();
  if (peak < 1.3 * median) return {0, 0};
  // The centroid of the brightest texels: a clipped highlight is a plateau whose argmax is
  // anywhere on it.
  at::Tensor top = (masked >= 0.95 * peak).to(at::kFloat);
  const double count = top.sum().item<double>();
  return {(top * x).sum().item<double>() / count, (top * y).sum().item<double>() / count};
}

// Per-channel exposure: the median ratio of the photo to a render, over unmasked pixels
// that are neither black in the photo nor in the render.
std::array<double, 3> exposure(const at::Tensor& photo, const at::Tensor& render,
                               const at::Tensor& mask) {
  std::array<double, 3> e{1, 1, 1};
  for (int c = 0; c < 3; ++c) {
    at::Tensor p = photo.select(1, c), r = render.select(1, c);
    at::Tensor valid = (mask.select(1, 0) > 0.5) & (p > 0.01) & (r > 0.005);
    if (valid.sum().item<int64_t>() < 16) continue;
    e[c] = std::exp((p.index({valid}).log() - r.index({valid}).log()).median().item<double>());
  }
  return e;
}

at::Tensor channel_scale(const std::array<double, 3>& e, const at::TensorOptions& options) {
  return at::tensor({float(e[0]), float(e[1]), float(e[2])}, options).view({1, 3, 1, 1});
}

double log_l1(const at::Tensor& photo, const at::Tensor& render, const at::Tensor& mask) {
  constexpr double eps = 0.01;
  at::Tensor d = ((photo + eps).log() - (render.clamp_min(0) + eps).log()).abs() * mask;
  return d.sum().item<double>() / (3 * mask.sum().item<double>() + 1e-9);
}

// The diffuse term A (radiance per unit diffuse albedo) and the specular radiance S of maps
// with the given normal, roughness and specular: radiance = diffuse * A + S.
struct Terms {
  at::Tensor a, s;
};
Terms lobe_terms(const at::Tensor& normal, const at::Tensor& roughness,
                 const at::Tensor& specular, const FlashGeometry& geometry) {
  at::Tensor zeros = at::zeros({1, 3, normal.size(2), normal.size(3)}, normal.options());
  at::Tensor s = render_flash({normal, zeros, roughness, specular}, geometry);
  at::Tensor with_white = render_flash({normal, zeros + 1, roughness, specular}, geometry);
  return {with_white - s, s};
}

// One explanation of the photo's lobe and what it implies.
struct Hypothesis {
  at::Tensor roughness, specular;
  Terms terms;
  std::array<double, 3> exposure{1, 1, 1};
  at::Tensor diffuse;  // what the photo implies under this lobe and exposure, unfilled
  at::Tensor weight;   // how far each pixel's implied diffuse can be trusted, [1,1,H,W]
  double score = std::numeric_limits<double>::infinity();
  double finish_roughness = 0;  // the uniform finish's roughness (dielectric hypotheses)
};

// The best of the finish hypotheses `finish(roughness)` makes: a log grid over the options'
// range, then a golden-section search between the best candidate's neighbours (near the
// highlight the lobe of a dark dielectric outshines its diffuse many times, so a small
// roughness error already digs a hole or raises a bump in the implied diffuse).
template <typename Finish>
Hypothesis best_finish(const Finish& finish, const RefineOptions& o, int& renders) {
  Hypothesis best;
  const int n = std::max(3, o.roughness_candidates);
  const double step = std::log(o.max_roughness / o.min_roughness) / (n - 1);
  int best_k = 0;
  for (int k = 0; k < n; ++k) {
    Hypothesis h = finish(o.min_roughness * std::exp(step * k));
    ++renders;
    if (h.score < best.score) {
      best = std::move(h);
      best_k = k;
    }
  }
  double lo = std::log(o.min_roughness) + step * std::max(0, best_k - 1);
  double hi = std::log(o.min_roughness) + step * std::min(n - 1, best_k + 1);
  constexpr double kGolden = 0.6180339887498949;
  for (int i = 0; i < o.roughness_search_steps; ++i) {
    const double a = hi - kGolden * (hi - lo), b = lo + kGolden * (hi - lo);
    Hypothesis ha = finish(std::exp(a)), hb = finish(std::exp(b));
    renders += 2;
    if (ha.score < hb.score)
      hi = b;
    else
      lo = a;
    for (Hypothesis* h : {&ha, &hb})
      if (h->score < best.score) best = std::move(*h);
  }
  return best;
}

Svbrdf refine_one(const Svbrdf& net, const at::Tensor& photo, const RefineOptions& o,
                  RefineReport& report) {
  const auto started = std::chrono::steady_clock::now();
  at::Tensor mask = (photo.amax(1, true) < o.clip_level).to(at::kFloat);
  report.masked_share = 1.0 - mask.mean().item<double>();

  const FlashGeometry geometry = o.estimate_flash ? flash_geometry_of(photo) : FlashGeometry{};
  report.flash_x = geometry.flash_x;
  report.flash_y = geometry.flash_y;
  const at::Tensor radius =
      radius_from(photo.size(2), photo.size(3), 0.5 * geometry.flash_x, 0.5 * geometry.flash_y);
  // Far from the highlight the network's diffuse is the level reference: the photo cannot
  // tell albedo from exposure, and the network's guess of that is all there is.
  const at::Tensor outer = mask * (radius >= kOuterRadius).to(at::kFloat).view_as(mask);
  const at::Tensor level_mask = outer.sum().item<double>() >= 100 ? outer : mask;

  auto explain = [&](Hypothesis& h) {
    const at::Tensor render = net.diffuse * h.terms.a + h.terms.s;
    h.exposure = exposure(photo, render, level_mask);
    const at::Tensor target = photo / channel_scale(h.exposure, photo.options());
    h.diffuse = ((target - h.terms.s) / h.terms.a.clamp_min(1e-6)).clamp(0.0, 1.0);
    // Where the lobe outshines the diffuse, a small error in the lobe is a large one in the
    // implied diffuse: those pixels count by the diffuse's share of their radiance.
    // The share is taken at the hypothesis' mean diffuse far from the highlight, not at each
    // pixel's own value, which would favour the pixels whose error made them bright.
    const at::Tensor level = (h.diffuse * level_mask).sum({2, 3}, true) /
                             level_mask.sum().clamp_min(1.0);
    const at::Tensor diffuse_part = luminance(level * h.terms.a);
    h.weight = mask * (diffuse_part / (diffuse_part + luminance(h.terms.s)).clamp_min(1e-9));
    h.score = radial_variance(h.diffuse, h.weight, radius);
  };
  Hypothesis network;
  network.roughness = net.roughness;
  network.specular = net.specular;
  network.terms = lobe_terms(net.normal, net.roughness, net.specular, geometry);
  explain(network);
  report.photo_error_before =
      log_l1(photo,
             (net.diffuse * network.terms.a + network.terms.s) *
                 channel_scale(network.exposure, photo.options()),
             mask);

  // The network's explanation is suspect when it reads the material as a metal and digs a
  // hole into the diffuse under the highlight: its failure on glossy dielectrics. Only then
  // is a dielectric tried against it, and kept when its implied diffuse is flatter.
  report.network_specular = luminance(net.specular).mean().item<double>();
  report.network_hole = centre_over_ring(net.diffuse, radius);
  const bool suspect = report.network_specular >= o.metal_read_specular &&
                       report.network_hole <= o.hole_ratio;
  if (!suspect) {
    report.milliseconds = std::chrono::duration<double, std::milli>(
                              std::chrono::steady_clock::now() - started)
                              .count();
    report.photo_error_after = report.photo_error_before;
    report.exposure = network.exposure;
    return net;
  }

  // A uniform finish (a varnish, a glaze, a polish): grey specular, one roughness everywhere.
  const at::Tensor grey = at::full_like(net.specular, kDielectricSpecular);
  auto finish = [&](double roughness) {
    Hypothesis h;
    h.finish_roughness = roughness;
    h.specular = grey;
    h.roughness = at::full_like(net.roughness, roughness);
    h.terms = lobe_terms(net.normal, h.roughness, h.specular, geometry);
    explain(h);
    return h;
  };
  Hypothesis dielectric = best_finish(finish, o, report.renders);
  const bool use_dielectric = dielectric.score < network.score;
  report.dielectric = use_dielectric;
  report.finish_roughness = dielectric.finish_roughness;
  report.network_score = network.score;
  report.dielectric_score = dielectric.score;
  const Hypothesis& chosen = use_dielectric ? dielectric : network;
  report.exposure = chosen.exposure;

  Svbrdf out = net;
  if (use_dielectric) {
    // The network's texture under the radial gain that the dielectric's photo-implied diffuse
    // asks for (it fills a hole under the highlight), with the dielectric's lobe.
    const at::Tensor gain = radial_gain(net.diffuse, dielectric.diffuse, dielectric.weight, radius);
    out = {net.normal, (net.diffuse * gain).clamp(0.0, 1.0), dielectric.roughness,
           dielectric.specular};
  }
  report.photo_error_after =
      log_l1(photo,
             (out.diffuse * chosen.terms.a + chosen.terms.s) *
                 channel_scale(chosen.exposure, photo.options()),
             mask);
  report.milliseconds = std::chrono::duration<double, std::milli>(
                            std::chrono::steady_clock::now() - started)
                            .count();
  return out;
}

}  // namespace

at::Tensor photo_exposure(const at::Tensor& photo, const at::Tensor& render, const at::Tensor& mask) {
  at::NoGradGuard no_grad;
  return channel_scale(exposure(photo, render.detach(), mask), photo.options());
}

RefineOptions refine_options_for_renders(int renders) {
  if (renders < kMinRefineRenders || renders > kMaxRefineRenders) {
    throw Error(ErrorCode::kInvalidArgument,
                "refinement renders must be " + std::to_string(kMinRefineRenders) + " to " +
                    std::to_string(kMaxRefineRenders) + ", got " + std::to_string(renders));
  }
  RefineOptions o;
  o.roughness_candidates = std::min(renders, 16);
  o.roughness_search_steps = (renders - o.roughness_candidates) / 2;
  return o;
}

FlashGeometry flash_geometry_of(const at::Tensor& photo) {
  FlashGeometry geometry;
  const auto c = highlight_centre(photo, 0.5 * kMaxFlashOffset + 1.0 / double(photo.size(3)));
  geometry.flash_x = 2 * c[0];
  geometry.flash_y = 2 * c[1];
  return geometry;
}

Svbrdf refine_maps(const Svbrdf& predicted, const at::Tensor& photos, const RefineOptions& options,
                   std::vector<RefineReport>* reports) {
  predicted.check();
  if (!photos.defined() || photos.dim() != 4 || photos.size(1) != 3 ||
      photos.size(0) != predicted.batch() || photos.size(2) != predicted.height() ||
      photos.size(3) != predicted.width()) {
    throw Error(ErrorCode::kInvalidArgument,
                "refinement needs photos [B,3,H,W] matching the predicted maps");
  }
  at::NoGradGuard no_grad;
  const Svbrdf maps = predicted.to(at::kFloat);
  const at::Tensor p = photos.to(at::kFloat);
  std::vector<Svbrdf> parts;
  std::vector<RefineReport> list(size_t(maps.batch()));
  for (int64_t b = 0; b < maps.batch(); ++b) {
    parts.push_back(refine_one(maps.slice(b, 1), p.narrow(0, b, 1), options, list[size_t(b)]));
  }
  if (reports) *reports = std::move(list);
  return cat(parts);
}

}  // namespace flashmat
