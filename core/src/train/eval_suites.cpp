// The fixed evaluation suites and the glossy-dielectric checks; see eval.h.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>
#include <utility>

#include "flashmat/base/error.h"
#include "flashmat/maps/map_io.h"  // luminance
#include "flashmat/train/eval.h"
#include "flashmat/train/train.h"  // kTestSeed

namespace flashmat {
namespace {

constexpr uint64_t kGlossySuiteSeed = 0x6C055EEDull;
constexpr uint64_t kReliefSuiteSeed = 0x4E11EF5Dull;

// Per-sample, per-channel means of `x` [B,C,H,W] over the central disk (radius 0.15 of the
// width, where the flash highlight is) and over the ring around it (0.25-0.4): two [B,C].
std::pair<at::Tensor, at::Tensor> disk_and_ring_means(const at::Tensor& x) {
  const int64_t H = x.size(2), W = x.size(3);
  at::Tensor ys = (at::arange(H, at::kFloat) + 0.5 - H / 2.0) / double(W);
  at::Tensor xs = (at::arange(W, at::kFloat) + 0.5 - W / 2.0) / double(W);
  at::Tensor r = (ys.view({H, 1}).square() + xs.view({1, W}).square()).sqrt();
  at::Tensor disk = (r < 0.15).to(at::kFloat), ring = ((r >= 0.25) & (r < 0.4)).to(at::kFloat);
  return {(x * disk).sum({2, 3}) / disk.sum(), (x * ring).sum({2, 3}) / ring.sum()};
}

// Per-sample ratio of the mean of `x` [B,1,H,W] over the central disk to that over the ring.
at::Tensor centre_over_ring(const at::Tensor& x) {
  auto [c, a] = disk_and_ring_means(x);
  return (c / a.clamp_min(1e-6)).squeeze(1);
}

// Per-sample chromaticity (rgb shares) of the disk's mean diffuse minus the ring's: [B,3].
at::Tensor centre_tint_shift(const at::Tensor& diffuse) {
  auto [c, a] = disk_and_ring_means(diffuse);
  return c / c.sum(1, true).clamp_min(1e-6) - a / a.sum(1, true).clamp_min(1e-6);
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

EvalSuite parse_eval_suite(const std::string& name) {
  if (name == "test") return EvalSuite::kTest;
  if (name == "glossy") return EvalSuite::kGlossy;
  if (name == "relief") return EvalSuite::kRelief;
  throw Error(ErrorCode::kInvalidArgument,
              "unknown suite '" + name + "' (known: test, glossy, relief)");
}

const char* eval_suite_name(EvalSuite suite) {
  switch (suite) {
    case EvalSuite::kGlossy:
      return "glossy";
    case EvalSuite::kRelief:
      return "relief";
    default:
      return "test";
  }
}

EvalSet suite_eval_set(EvalSuite suite, const SynthConfig& config, int64_t samples, uint64_t seed) {
  SynthConfig c = config;
  switch (suite) {
    case EvalSuite::kTest:
      return procedural_eval_set(c, samples, seed ? seed : kTestSeed);
    case EvalSuite::kGlossy: {
      c.classes = {"paint", "plastic", "leather", "wood", "stone", "tiles"};
      c.class_weights.clear();
      c.mix_probability = 0;
      c.gloss_probability = 1;
      c.gloss_dark_share = 1;
      EvalSet set = procedural_eval_set(c, samples, seed ? seed : kGlossySuiteSeed);
      set.source = "glossy suite, " + set.source;
      return set;
    }
    case EvalSuite::kRelief: {
      c.classes = {"leather", "wood", "fabric", "stone", "tiles", "ground", "metal"};
      c.class_weights.clear();
      auto strong = [](const Svbrdf& m) {
        return tilt_degrees(m.normal).median().item<double>() >= kStrongReliefDegrees;
      };
      EvalSet set = procedural_eval_set(c, samples, seed ? seed : kReliefSuiteSeed, strong);
      set.source = "relief suite, " + set.source;
      return set;
    }
  }
  throw Error(ErrorCode::kInvalidArgument, "unknown suite");
}

std::vector<GlossCheck> gloss_checks(const Svbrdf& predicted, const Svbrdf& truth) {
  at::NoGradGuard no_grad;
  at::Tensor spec = predicted.specular.to(at::kFloat).mean({1, 2, 3});
  at::Tensor ratio = centre_over_ring(luminance(predicted.diffuse.to(at::kFloat))) /
                     centre_over_ring(luminance(truth.diffuse.to(at::kFloat))).clamp_min(1e-6);
  at::Tensor tint = (centre_tint_shift(predicted.diffuse.to(at::kFloat)) -
                     centre_tint_shift(truth.diffuse.to(at::kFloat)))
                        .abs()
                        .sum(1);
  std::vector<GlossCheck> out;
  for (int64_t b = 0; b < spec.size(0); ++b)
    out.push_back({spec[b].item<double>(), ratio[b].item<double>(), tint[b].item<double>()});
  return out;
}

std::vector<GlossCheck> gloss_checks(const MapPredictor& method, const EvalSet& set,
                                     int64_t batch) {
  if (!set.maps.normal.defined())
    throw Error(ErrorCode::kInvalidArgument, "gloss checks need ground-truth maps");
  std::vector<GlossCheck> out;
  for (int64_t i = 0; i < set.size(); i += batch) {
    const int64_t n = std::min(batch, set.size() - i);
    Svbrdf p = method(set.photos.narrow(0, i, n));
    for (const auto& g : gloss_checks(p, set.maps.slice(i, n))) out.push_back(g);
  }
  return out;
}

std::vector<std::string> darkness_groups(const Svbrdf& truth) {
  if (!truth.diffuse.defined())
    throw Error(ErrorCode::kInvalidArgument, "darkness groups need ground-truth maps");
  at::NoGradGuard no_grad;
  const at::Tensor level = luminance(truth.diffuse.to(at::kFloat)).mean({1, 2, 3});
  std::vector<std::string> out;
  for (int64_t b = 0; b < level.size(0); ++b) {
    const double l = level[b].item<double>();
    out.push_back(l < 0.02  ? "near-black (< 0.02)"
                  : l < 0.1 ? "dark (0.02-0.1)"
                            : "light (>= 0.1)");
  }
  return out;
}

std::string gloss_markdown(const std::vector<GlossCheck>& checks,
                           const std::vector<std::string>& groups) {
  if (checks.size() != groups.size() || checks.empty())
    throw Error(ErrorCode::kInvalidArgument, "gloss_markdown: one group per check needed");
  std::map<std::string, std::vector<GlossCheck>> by;
  for (size_t i = 0; i < checks.size(); ++i) {
    by[groups[i]].push_back(checks[i]);
    by["all"].push_back(checks[i]);
  }
  std::ostringstream out;
  out << "| group | samples | specular in " << kDielectricSpecularMin << "-"
      << kDielectricSpecularMax << " | centre/ring in " << kCentreRatioMin << "-" << kCentreRatioMax
      << " | hole (below " << kCentreRatioMin << ") | bright centre (above " << kCentreRatioMax
      << ") | median specular | median centre/ring | tint shift above " << kCentreTintMax
      << " | median tint shift |\n|---|---|---|---|---|---|---|---|---|---|\n";
  auto row = [&](const std::string& name, const std::vector<GlossCheck>& v) {
    int spec_ok = 0, ratio_ok = 0, hole = 0, bright = 0, tinted = 0;
    std::vector<double> specs, ratios, tints;
    for (const auto& g : v) {
      spec_ok +=
          g.mean_specular >= kDielectricSpecularMin && g.mean_specular <= kDielectricSpecularMax;
      ratio_ok += g.centre_ratio >= kCentreRatioMin && g.centre_ratio <= kCentreRatioMax;
      hole += g.centre_ratio < kCentreRatioMin;
      bright += g.centre_ratio > kCentreRatioMax;
      tinted += g.centre_tint > kCentreTintMax;
      specs.push_back(g.mean_specular);
      ratios.push_back(g.centre_ratio);
      tints.push_back(g.centre_tint);
    }
    char buf[256];
    const double n = double(v.size());
    std::snprintf(
        buf, sizeof buf,
        "| %s | %zu | %.0f %% | %.0f %% | %.0f %% | %.0f %% | %.4f | %.3f | %.0f %% | %.3f |\n",
        name.c_str(), v.size(), 100.0 * spec_ok / n, 100.0 * ratio_ok / n, 100.0 * hole / n,
        100.0 * bright / n, median(specs), median(ratios), 100.0 * tinted / n, median(tints));
    out << buf;
  };
  for (const auto& [name, v] : by)
    if (name != "all") row(name, v);
  row("all", by["all"]);
  return out.str();
}

}  // namespace flashmat
