// Synthetic training data: procedural materials (materials.h), perturbed, mixed in pairs and
// randomly oriented, rendered as phone flash photos with camera effects. The trainer draws
// batches on the fly; `flashmat-synth` writes them to disk in the paper's dataset format.
//
// The photo simulation: a flash rendering (render.h) with the flash at a random offset from
// the lens, exposure jitter and a phone's metering, white-balance jitter, shot and read noise,
// an optional highlight roll-off, clipping to [0,1], optional sharpening, 8-bit quantisation of
// the sRGB-encoded value (returned linear), and optional JPEG compression.
//
// The defaults are the current generator version (kGeneratorVersion); SynthConfig::for_version
// gives the settings of older ones, for reruns of models trained on them. A model's numbers
// only compare on the same version.
//
// Everything random comes from the caller's CPU generator, so a seed reproduces a batch
// exactly whatever the device. A Synthesizer is immutable after construction: `next` is safe
// to call from several threads at once, each with its own generator.
#pragma once

#include <ATen/ATen.h>

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "flashmat/base/capture_geometry.h"
#include "flashmat/maps/dihedral.h"  // the orientation step
#include "flashmat/maps/svbrdf.h"
#include "flashmat/synth/materials.h"

namespace flashmat {

// The generator version this code draws by default (the fixed test sets', the selection set's
// and the suites'; the version a model was trained on is in its metadata), the oldest one it
// can still draw, and the newest.
constexpr int kGeneratorVersion = 12;
constexpr int kOldestGeneratorVersion = 2;
constexpr int kNewestGeneratorVersion = 13;
// Throws Error(kInvalidArgument) for a version outside [kOldestGeneratorVersion,
// kNewestGeneratorVersion].
void check_generator_version(int version);
constexpr double kGlossBlackMeanMax = 0.05;  // near-black finishes' mean diffuse, upper bound
// Largest log gain the scene white balance gives one channel (a factor of 2 either way): a
// phone's white balance covers a bounded range of colour temperatures.
constexpr double kSceneWhiteBalanceMaxLog = 0.7;

struct CameraEffects {
  double max_flash_offset = kMaxFlashOffset;  // flash offset from the lens, uniform in a disc
  double exposure_stops = 0.5;    // exposure scale 2^U(-stops, +stops)
  // Std of the per-channel log gains (mean gain 1). Phones balance for the scene, not for the
  // flash, so a flash highlight is often visibly warm or cool: a tint that is the light's, not a
  // coloured (metallic) specular.
  double white_balance = 0.12;
  double shot_noise_max = 2e-3;   // shot-noise variance per unit signal, log-uniform up to this
  double read_noise_max = 4e-3;   // read-noise std, log-uniform up to this
  // Metering: a phone exposes dark materials longer and bright ones shorter. Each photo's gain
  // is (reference / its mean)^a with a ~ U(0, auto_exposure), bounded to [1/max_metering_gain,
  // max_metering_gain]: 0 is a fixed
  // exposure, 1 normalises the photo's mean (and loses the albedo's absolute level). Version 5
  // draws up to 1 (was 0.5): a flash photo's exposure is set by a pre-flash that nearly
  // normalises, which is what makes a dark varnish's highlight bright and broad in a phone
  // photo (a single dielectric lobe fits those photos only at gains near 4).
  double auto_exposure = 1.0;
  double max_metering_gain = 8.0;  // 3 stops either way (version 5; 4 before)
  // True (version 7, not the default): metering pulls the photo's mean as recorded (clipped at
  // 1, as a phone meters its own frames) towards the reference, so a photo whose flash
  // highlight clips is exposed longer than its unclipped mean implies; a metering boost
  // (simulate_flash_photo's `metering_boost`) applies only to photos recording darker than the
  // reference, and scales the gain bound in stops as it scales the strength. False (versions 6
  // and before): the unclipped mean, the boost on every boosted photo within
  // max_metering_gain, so a darkened finish still brighter than the reference is metered
  // darker than drawn.
  bool meter_recorded = false;
  // Version 12 and later (4; 0 before): the photo falls off towards its edges faster than a bare
  // point light's irradiance does, by cos(theta)^k with k ~ U(0, flash_falloff_max) per photo and
  // theta a pixel's angle off the optical axis: a phone flash's LED sits behind a lens that
  // narrows its beam, and a phone's lens-shading correction leaves some vignetting. Applied
  // before metering, as the phone meters what its sensor records. Real phone flash photos
  // fall off as k ~ 1.5-4 would (models/README.md session 28); the simulation before
  // version 12 as k = 0, so a network trained on it darkens the diffuse towards the edges.
  double flash_falloff_max = 4.0;
  // Version 13 only (0.4; 0 otherwise, not the default): a phone's automatic white balance
  // adapts partly to the scene. Each photo's per-channel log gains are pulled by a ~ U(0,
  // scene_white_balance_max) towards the grey world (the render's mean colour divided out),
  // each channel's pull bounded to +-kSceneWhiteBalanceMaxLog, on top of the white_balance
  // jitter. So the flash highlight on a strongly coloured material leans to the opposite tint
  // (a blue wood's warmer than a red wood's), rather than one independent of the material.
  // The two varnished woods of shared/samples suggest a ~ 0.2 (docs/materials.md).
  double scene_white_balance_max = 0.0;
  // Phones roll highlights off instead of clipping them at once: with this probability a photo
  // goes through a shoulder, linear up to a knee ~ U(0.4, 0.9), then 1 - (1 - knee) e^-t
  // (t = (x - knee) / (1 - knee)), which widens a bright flash highlight into a plateau.
  double highlight_rolloff_probability = 0.5;
  // Phones sharpen: with this probability the display-encoded photo gets an unsharp mask of
  // amount ~ U(0.3, 1.2) over a 3x3 binomial blur, which rings around highlights and edges.
  double sharpen_probability = 0.5;
  bool quantize = true;           // 8-bit sRGB quantisation (the LDR photo a phone stores)
  double jpeg_probability = 0.3;  // share of samples JPEG-compressed (CPU round trip)
  int jpeg_quality_min = 70;      // JPEG quality drawn uniformly in [min, max]
  int jpeg_quality_max = 95;
};

struct SynthConfig {
  int64_t size = 256;                // output maps and photos are size x size
  std::vector<std::string> classes;  // class names to draw from; empty = all nine
  // Draw weight of a class relative to 1 for the others (absent: 1): metals are rarer among
  // the materials people photograph than one class in nine.
  std::map<std::string, double> class_weights = {{"metal", 0.5}};
  double mix_probability = 0.3;  // share of samples that blend two materials
  // Share of main materials of the classes that take a clear finish (paint, plastic, leather,
  // wood, stone, tiles) given a glossy one: varnish, lacquer, polish or glaze, roughness
  // log-uniform in [0.05, 0.45] keeping some of the material's own roughness pattern.
  double gloss_probability = 0.3;
  // Share of those glossy samples whose diffuse is also darkened x U(0.1, 0.5): black leather,
  // dark varnished wood, granite, dark paint, where the flash highlight outshines the diffuse.
  double gloss_dark_share = 0.5;
  // Share of the darkened ones that are near-black instead (version 4): diffuse rescaled to a
  // mean log-uniform in [gloss_black_mean_min, kGlossBlackMeanMax] under a broad finish,
  // roughness log-uniform in [0.15, 0.5], so the specular lobe outshines the diffuse over most
  // of the photo, as on dark varnished wood and black leather (a metal explains such a photo at
  // the capture view as well; only the grey 0.04 specular and the training data tell them
  // apart).
  double gloss_black_share = 0.5;
  double gloss_black_mean_min = 0.003;  // version 5; 0.01 before
  // Metering strength multiplier for the photos of darkened and near-black glossy finishes
  // (version 6; 1 before). Phones expose nearly every flash photo to a similar mean (real
  // flash photos of varnish, knit and paint alike lie at a mean of 0.14-0.26 linear), so a dark
  // varnish photographs as a bright broad lobe over a dark diffuse; if only metals' photos
  // look like that, a network learns to read it as metal. Strengths above 1 overshoot the
  // reference; CameraEffects::meter_recorded says within which bound, and what happens
  // to a darkened finish whose photo is still brighter than the reference.
  double dark_gloss_metering_boost = 2.0;
  // Version 8 only (0.6 and 0.0008; 0 otherwise): a clear finish that is not uniform, so that
  // a grain-patterned highlight is not only a metal's. The glossy samples' roughness is
  // multiplied by exp(s f), s ~ U(0, finish_sheen_variation), f a unit field mixing, with a
  // weight w ~ U(-1, 1) (its sign included), the material's fine diffuse structure (open
  // grain, pores) with low-frequency patches (wear, brush marks); and the finish sinks into
  // that structure by U(0, finish_pore_depth) plane units per unit of it. The specular albedo
  // stays the material's.
  double finish_sheen_variation = 0.0;
  double finish_pore_depth = 0.0;
  // Version 9 (0.4; 0 before): share of the main materials of the classes people often own
  // in black, white or grey (leather, plastic, paint, tiles) whose diffuse is desaturated to a
  // tint of U(0, 0.2) of its chroma, keeping its luminance, before any finish darkens it.
  // Versions 6-8 never draw grey leather or plastic.
  double achromatic_share = 0.0;
  // Version 10 and later (0.5; 0 before and in versions 7-9): share of the glossy samples whose
  // clear finish levels the material's relief, multiplying its slopes by U(0, 0.5). A thick varnish
  // or lacquer fills texture in, so a dark glossy dielectric often shows a clean broad highlight,
  // which T reads as a metal's (models/README.md session 24: glints are its dielectric cue).
  double finish_levelling_share = 0.5;
  // Parameter ranges of a class's generator other than its defaults (materials.h), by class
  // name. Version 11 and later make half the woods rift-sawn (materials.h, wood's
  // rift_chance; 0 before); older versions change more ranges.
  std::map<std::string, ParameterOverrides> class_overrides = {
      {"wood", {{"rift_chance", {0.5, 0.5}}}}};
  // A label: the generator version these settings are, recorded in trained weights' metadata
  // ("flashmat-synth/N") and in evaluation sets' names. Only for_version sets it with the
  // settings it names; change settings by hand and the label no longer says what was drawn.
  int version = kGeneratorVersion;
  bool dihedral = true;  // random 90-degree rotations and mirror flips
  CameraEffects camera;
  std::string device = "cpu";  // where the batch is built: "cpu" or "cuda[:N]"

  // Throws Error(kInvalidArgument) naming the offending field.
  void validate() const;

  // The settings of generator version `version` (kOldestGeneratorVersion..
  // kNewestGeneratorVersion), so that every stage of the model's training chain can be rerun
  // on the data it saw:
  //   13 (not the default): version 12 with a scene-adapted white balance
  //      (CameraEffects::scene_white_balance_max 0.4). Its stage A13 (models/README.md,
  //      session 31) was worse than Y3 on version 12's sets;
  //   12: the defaults above: version 11 with a flash beam that falls off towards the
  //      photo's edges (CameraEffects::flash_falloff_max 4). The default since session 29
  //      (models/README.md): the shipped model Y was trained on it, and it is the version
  //      whose photos are most like phone flash photos;
  //   11: version 10 with rift-sawn woods (wood's rift_chance 0.5): dense, straight,
  //      high-contrast streaks, as on stained furniture and veneers;
  //   10: version 6 with levelling clear finishes (finish_levelling_share); none of
  //      versions 7-9's changes. Its probe stage (v10p, session 24) read the red varnished
  //      wood worse than version 6's;
  //   9: version 6 with achromatic leather, plastic, paint and tiles (achromatic_share);
  //      not version 7's metering nor version 8's finish. Its stage (v9a, models/README.md
  //      session 24) read the red varnished wood worse;
  //   8: version 6 with a non-uniform clear finish (finish_sheen_variation,
  //      finish_pore_depth); not version 7's metering. Not adopted, for the same reason
  //      (v8a, session 24);
  //   7: version 6 metering the recorded (clipped) photo, the boost only brightening and
  //      widening its bound (CameraEffects::meter_recorded). Not adopted: the stage trained
  //      on it (O, models/README.md session 20) read a real varnished wood worse;
  //   6: version 5 with the darkened and near-black glossy finishes metered at strength up
  //      to 2 (dark_gloss_metering_boost), and the default of sessions 19-28. Only those
  //      photos: a global exposure spread (a first, unshipped definition of version 6)
  //      brightens metals as much, and brightness keeps telling the two apart;
  //   5: version 6 without the boost (metering up to full strength, gains 1/8-8, near-black
  //      finishes from 0.003);
  //   4: metering strength up to 0.5, gains 1/4-4, near-black finishes from 0.01 (settings
  //      of the code that drew version 4, so the same batches for a seed);
  //   3: version 4 without near-black finishes;
  //   2: version 3 without phone sharpening and JPEG, white balance 0.05, wood grain 0.3-1.
  // Versions 2 and 3 draw the same distributions as their code did, not the same batches for
  // a seed (the random stream gained draws since). Version 1 is gone (its relief was not a
  // parameter). Throws Error(kInvalidArgument) for another version.
  static SynthConfig for_version(int version);
  // class_overrides' entry for a class, or none.
  ParameterOverrides overrides_for(const std::string& class_name) const;
};

struct SynthesisBatch {
  at::Tensor photo;      // [B,3,S,S] linear, in [0,1], 8-bit quantised in sRGB when enabled
  Svbrdf maps;           // [B,*,S,S] the ground truth
  at::Tensor class_ids;  // [B] int64: class of each sample's main material
};

class Synthesizer {
 public:
  // Validates the configuration and builds one generator per class.
  explicit Synthesizer(SynthConfig config);

  // A batch of `batch` fresh samples, on the configured device.
  SynthesisBatch next(int64_t batch, at::Generator& gen) const;

  const SynthConfig& config() const { return config_; }
  const std::vector<int>& class_ids() const { return class_ids_; }

 private:
  SynthConfig config_;
  std::vector<int> class_ids_;                                  // the classes drawn from
  std::vector<double> class_cdf_;                               // cumulative draw weights
  std::vector<bool> takes_gloss_;                               // indexed by class id
  std::vector<bool> takes_achromatic_;                          // indexed by class id
  std::vector<std::unique_ptr<MaterialGenerator>> generators_;  // indexed by class id
};

// Convenience: one batch without keeping a Synthesizer.
SynthesisBatch synthesize(int64_t batch, const SynthConfig& config, at::Generator& gen);

// The photo a phone would store of `maps` under its flash, with the effects above.
// `metering_boost`, if defined, is a [B] float CPU tensor multiplying each photo's metering
// strength (1: as drawn; see CameraEffects::meter_recorded); it draws nothing, so the
// random stream is the same either way.
at::Tensor simulate_flash_photo(const Svbrdf& maps, const CameraEffects& effects,
                                at::Generator& gen, const at::Tensor& metering_boost = {});

// A CPU generator seeded with `seed` (tools, tests, benchmarks).
at::Generator make_cpu_generator(uint64_t seed);

}  // namespace flashmat
