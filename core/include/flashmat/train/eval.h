// Evaluation as in the paper's Table 1: RMSE of each map in [0,1] (normal as (n+1)/2, diffuse,
// specular, roughness) and the re-rendering RMSE, averaged over a fixed set of point lights,
// on a procedural test set with a fixed seed or on a dataset folder. Methods are functions
// from photos to maps, so the network and the built-in baselines are measured the same way:
//   "naive": diffuse = the linear input, flat normal, roughness 0.5, specular 0.04;
//   "mean maps": the average maps of the training distribution (per-channel means of
//     generated samples with a fixed seed), whatever the input.
// Re-rendering: the capture camera (render.h FlashGeometry) and each of the
// kEvaluationLights point lights (intensity pi d^2 for the light's distance d to the plane
// centre); renders clipped to [0,1] (an LDR image) before the RMSE. Per-sample RMSEs are
// averaged over samples.
#pragma once

#include <array>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include <ATen/ATen.h>

#include "flashmat/base/symmetries.h"
#include "flashmat/maps/svbrdf.h"
#include "flashmat/model/network.h"
#include "flashmat/photo/photo.h"
#include "flashmat/refine/refine.h"
#include "flashmat/refine/upsample.h"
#include "flashmat/synth/synth.h"

namespace flashmat {

// A batch of photos [B,3,S,S] (linear) -> predicted maps.
using MapPredictor = std::function<Svbrdf(const at::Tensor& photos)>;

struct EvalSet {
  at::Tensor photos;   // [N,3,S,S] linear, CPU
  Svbrdf maps;         // ground truth, CPU
  std::string source;  // "procedural seed N" or the dataset path
  // Per-sample group for breakdowns: the main material's class on procedural sets; empty
  // when unknown (datasets, photos).
  std::vector<std::string> groups;
  int64_t size() const { return photos.defined() ? photos.size(0) : 0; }
};

// `samples` procedural samples drawn with `seed` (a seed never used for training). With
// `keep`, only the samples (maps [1,*,H,W]) it accepts, drawn on until there are `samples`;
// throws kInvalidArgument when 1000 batches do not give them.
EvalSet procedural_eval_set(const SynthConfig& config, int64_t samples, uint64_t seed,
                            const std::function<bool(const Svbrdf&)>& keep = {});
// The first `max_samples` files of a dataset folder (0 = all), centre-cropped to `resolution`.
// Throws kIoError for a missing or empty folder, kInvalidArgument for tiles that are too small.
EvalSet dataset_eval_set(const std::string& dir, int64_t resolution, int64_t max_samples = 0);
// Photos without ground truth (maps left undefined): every .jpg/.jpeg/.png in `dir`, sorted by
// name, prepared as the service does (photo.h). Throws kIoError for a missing or empty folder
// and the photo errors of prepare_photo.
EvalSet photo_folder_set(const std::string& dir, const PhotoOptions& options);
// The samples of `set` whose group (class) is one of `groups`, in set order: a closer look at
// one class of a suite without drawing another set. Throws kInvalidArgument when the set has
// no groups (datasets, photos) or no sample is in `groups`.
EvalSet only_groups(const EvalSet& set, const std::vector<std::string>& groups);

// The fixed suites of `flashmat-eval --suite`, each from its own seed (never a training seed):
//   kTest:   the training distribution (the default test set, kTestSeed);
//   kGlossy: the classes that take a clear finish (paint, plastic, leather, wood, stone,
//            tiles), every sample glossy and darkened (dark dielectrics are where real
//            photos fail), no mixing: the phone's
//            clipped flash highlight on dielectrics;
//   kRelief: the structured classes (leather, wood, fabric, stone, tiles, ground, metal),
//            keeping only samples whose median tilt is at least kStrongReliefDegrees.
enum class EvalSuite { kTest, kGlossy, kRelief };
constexpr double kStrongReliefDegrees = 6.0;
// "test", "glossy" or "relief"; throws Error(kInvalidArgument) naming the choices.
EvalSuite parse_eval_suite(const std::string& name);
const char* eval_suite_name(EvalSuite suite);
// `samples` samples of `suite` at `config.size`. `seed` 0 means the suite's own fixed seed.
EvalSet suite_eval_set(EvalSuite suite, const SynthConfig& config, int64_t samples,
                       uint64_t seed = 0);

// Does a prediction read a glossy dielectric as one? Per sample: the mean predicted specular
// (dielectrics: 0.02-0.08), and the "hole" ratio: the predicted diffuse luminance in the
// central disk (radius 0.15 of the width, where the flash highlight is) over the ring around
// it (0.25-0.4 of the width), divided by the same ratio of the true diffuse (1 = no hole
// beyond what the material has; the bar asks 0.8-1.25); and the centre's tint: how far the
// chromaticity (rgb shares) of the disk's mean predicted diffuse moves from the ring's, beyond
// the truth's move (L1 over the three shares; 0 = no colour change beyond the material's), the
// colour a highlight leaves in the diffuse when its tint is read as the material's.
struct GlossCheck {
  double mean_specular = 0;
  double centre_ratio = 1;
  double centre_tint = 0;
};
constexpr double kDielectricSpecularMin = 0.02, kDielectricSpecularMax = 0.08;
constexpr double kCentreRatioMin = 0.8, kCentreRatioMax = 1.25;
constexpr double kCentreTintMax = 0.05;  // a tint shift a reader sees as a coloured patch
std::vector<GlossCheck> gloss_checks(const Svbrdf& predicted, const Svbrdf& truth);
// Runs `method` over the set and returns gloss_checks for every sample, in set order.
std::vector<GlossCheck> gloss_checks(const MapPredictor& method, const EvalSet& set,
                                     int64_t batch = 8);
// A markdown table, one row per group (and "all"): samples, the share with a dielectric
// specular, the shares in band, with a hole and with a bright centre, the median specular and
// ratio, the share whose centre tint exceeds kCentreTintMax and the median tint.
std::string gloss_markdown(const std::vector<GlossCheck>& checks,
                           const std::vector<std::string>& groups);
// A group per sample by how dark its true diffuse is (mean luminance, linear): "near-black
// (< 0.02)", "dark (0.02-0.1)" or "light (>= 0.1)": the finishes whose highlight outshines
// their diffuse the most are where a hole is easiest to dig.
std::vector<std::string> darkness_groups(const Svbrdf& truth);

struct EvalMetrics {
  double normal = 0, diffuse = 0, roughness = 0, specular = 0;  // map RMSE in [0,1]
  double rendering = 0;  // re-rendering RMSE over kEvaluationLights
  // The same over the novel lights only (all but the flash): what a capture is for, and what
  // fitting the photo alone cannot improve.
  double relit = 0;
  int64_t samples = 0;
};

// The fixed point-light positions of the re-rendering metric (plane units; the camera is at
// (0, 0, 2.14)): the flash itself, four lights on a ring and three low, grazing ones.
extern const std::vector<std::array<double, 3>> kEvaluationLights;
constexpr size_t kFlashLightIndex = 0;  // kEvaluationLights' capture flash
// A point light at `position` (plane units) for a batch, with the evaluation's intensity
// (pi |position|^2: a white Lambertian texel at the plane's centre facing it renders 1).
Light evaluation_point_light(const std::array<double, 3>& position, int64_t batch,
                             const at::TensorOptions& options);
// Renders [B,3,H,W] of maps under evaluation light `index` seen by the capture camera,
// clipped to [0,1].
at::Tensor evaluation_render(const Svbrdf& maps, size_t index);

// Metrics with a name each: one per method, or one per group of samples.
using NamedMetrics = std::vector<std::pair<std::string, EvalMetrics>>;

// Where a method's error comes from: its metrics with one of its maps replaced by the ground
// truth at a time ("true normal", "true diffuse", "true roughness", "true specular"), with
// its diffuse scaled per channel to the truth's mean ("diffuse level corrected": the part of
// the error that is the photo's unknown exposure) and with all maps but the normal true.
// On sets larger than the network's side, three more rows say what detail above it is worth:
// the method's maps reduced to 256 px and upsampled bicubically, the same plus the truth's own
// detail above 256 px (a perfect detail recovery), and the truth itself at 256 px, bicubic.
// The first row is the method itself. Needs ground truth.
NamedMetrics error_attribution(const MapPredictor& method, const EvalSet& set, int64_t batch = 8);

// Runs `method` over the set in batches of `batch` and averages the metrics. With
// `per_sample`, also returns each sample's own metrics (samples = 1 each), in set order.
EvalMetrics evaluate(const MapPredictor& method, const EvalSet& set, int64_t batch = 8,
                     std::vector<EvalMetrics>* per_sample = nullptr);
// Averages per-sample metrics by group, groups sorted by name. Throws kInvalidArgument when
// the two lists differ in length or are empty.
NamedMetrics average_by_group(const std::vector<EvalMetrics>& per_sample,
                              const std::vector<std::string>& groups);

MapPredictor naive_baseline();
// Precomputed maps for a whole set, handed out in set order: each call returns the next
// photos.size(0) samples (evaluate() and write_contact_sheet() call in order from the first).
// Each copy of the predictor keeps its own position.
MapPredictor replay_method(Svbrdf all);
MapPredictor constant_maps_baseline(const Svbrdf& mean_maps);  // mean_maps: [1,*,1,1]
// Per-channel means of `samples` generated training maps (normal renormalised).
Svbrdf training_mean_maps(const SynthConfig& config, int64_t samples, uint64_t seed);
// The network (eval mode, deterministic), optionally under CPU bf16 autocast.
MapPredictor network_method(UNet net, bool bf16 = false, int symmetries = kDefaultSymmetries);
// For photos larger than kNetworkResolution: `method` on each photo reduced to that side, its
// maps upsampled guided by the photo (upsample.h, what captures do) or, without `guided`,
// bicubic (the baseline).
MapPredictor upsampled_method(MapPredictor method, bool guided);
// `method`'s maps refined against each photo (refine.h; experimental).
MapPredictor refined_method(MapPredictor method, const RefineOptions& options);
// `method`'s normals with their slopes (nx/nz, ny/nz) multiplied by `gain` (> 0) and
// renormalised: how far a method's normals are from their error-optimal height (a model
// that answers uncertain tilts with smaller ones scores better at some gain above 1).
// Throws kInvalidArgument for a gain outside [kMinSlopeGain, kMaxSlopeGain].
MapPredictor slope_gain_method(MapPredictor method, double gain);
// Gains beyond these turn any tilt flat or grazing: nothing left to learn from.
constexpr double kMinSlopeGain = 0.01, kMaxSlopeGain = 10.0;

// Results as JSON {"set": ..., "samples": N, "methods": {name: {metric: value}}} and as a
// markdown table (one row per method, the paper's columns).
std::string metrics_json(const std::vector<std::pair<std::string, EvalMetrics>>& results,
                         const std::string& set_description);
std::string metrics_markdown(const std::vector<std::pair<std::string, EvalMetrics>>& results);
// A markdown table of where the errors are: one row per group with its sample count, every
// method's re-rendering RMSE, the first method's over the second's (a ratio), and the first
// method's map RMSEs. `by_method` pairs each method's name with its average_by_group result;
// all must hold the same groups. Throws kInvalidArgument otherwise.
std::string group_markdown(const std::vector<std::pair<std::string, NamedMetrics>>& by_method);

// Contact sheet PNG: one row per sample (up to `rows`): input, then for the ground truth (when
// the set has maps; real photos have none) and each method its four maps and renders under two
// novel lights (kEvaluationLights 2 and 6).
// Tiles `tile` pixels; images sRGB-encoded for display, maps shown as stored. Throws kIoError.
void write_contact_sheet(const std::string& path, const EvalSet& set,
                         const std::vector<std::pair<std::string, MapPredictor>>& methods,
                         int rows = 4, int tile = 128);

}  // namespace flashmat
