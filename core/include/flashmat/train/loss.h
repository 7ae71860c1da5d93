// The paper's rendering loss: ground truth and prediction rendered under the same random
// lighting configurations (fresh for every sample of every batch), compared as
// mean |log(R_gt + 0.01) - log(R_pred + 0.01)| over all pixels, channels and configurations.
//   - 3 "diffuse" configurations: view and light directions drawn independently from the
//     cosine-weighted hemisphere, both at infinity (directional camera and light).
//   - 6 "specular" configurations: v from the cosine-weighted hemisphere, l = v * (-1,-1,1),
//     both shifted by a random plane point (U(-1,1), U(-1,1), 0) and placed at independent
//     distances exp(N(0.5, 0.75)) along their directions (point camera, point light).
// Light intensities (our choice; the renderer models the 1/d^2 fall-off the 2018 loss lacked):
// pi for directional lights and pi * d_light^2 for point lights, so a white Lambertian texel
// facing the light (at the shift point, for point lights) renders 1, as under the capture flash.
// The optional map term (follow-up work, weight 0.1) adds L1 on normal, log(diffuse + 0.01),
// roughness and log(specular + 0.01); optional extra terms weight the normal, log diffuse and
// log specular L1 alone, an imprint term compares the large-scale shape of diffuse and
// roughness, a grain term compares how much texture the diffuse holds cell by cell, and a
// capture-view term compares linear relit renders.
//
// All randomness comes from the caller's CPU generator; everything else runs on the maps'
// device. Pure functions: safe from several threads with separate generators.
#pragma once

#include <vector>

#include <ATen/ATen.h>

#include "flashmat/maps/svbrdf.h"
#include "flashmat/render/render.h"

namespace flashmat {

// Largest sin^2(theta) the hemisphere sampler returns: the paper's code keeps the disc radius
// slightly below 1 to avoid grazing directions (theta <= ~86 degrees here).
constexpr double kMaxHemisphereSinSq = 0.995;

// n unit directions [n,3] (float32, CPU) with density cos(theta) / pi on the hemisphere z > 0,
// restricted to sin^2(theta) <= max_sin_sq: r = sqrt(U * max_sin_sq), phi = 2 pi U,
// z = sqrt(1 - r^2).
at::Tensor sample_cosine_hemisphere(int64_t n, at::Generator& gen,
                                    double max_sin_sq = kMaxHemisphereSinSq);

struct RenderingLossOptions {
  int diffuse_configs = 3;   // directional view and light
  int specular_configs = 6;  // mirrored point camera and light
  double map_weight = 0.0;   // 0: the paper's loss; 0.1: "mixed" (rendering + 0.1 * map L1)
  // Extra L1 on the normal map alone: flat is a strong guess on gentle relief, and the
  // rendering loss alone lets normals absorb shading noise.
  double normal_weight = 0.0;
  // Extra L1 on log(diffuse + 0.01) and log(specular + 0.01), the map term's own measure: on
  // a glossy dielectric the rendering loss cannot tell a grey 0.04 specular over an even
  // diffuse from a brighter, tinted one over a darkened centre (both fit the flash view), so
  // only the maps themselves pull the answer to the dielectric most materials are.
  double diffuse_weight = 0.0;
  double specular_weight = 0.0;
  // Extra L1 on the large-scale shape of the diffuse (log of each channel's means over a
  // kImprintCells x kImprintCells grid) and the roughness (the same means, linear), each
  // with its own mean over the grid taken out. A flat material's albedo and finish know
  // nothing of where the flash was, so a hole, a baked highlight or a ring around it is an
  // error the per-pixel terms dilute over the whole map (the highlight covers a few percent
  // of it) and this term does not; the level, which a metered photo does not fix, is left to
  // them.
  double imprint_weight = 0.0;
  // Extra L1 on the diffuse's grain: in each cell of the same grid, the mean absolute
  // deviation of log(diffuse + offset) from the cell's mean, per channel. The imprint term
  // can fill a hole with a smooth patch; under a highlight the per-pixel terms then see the
  // lost grain as a small error spread over a few percent of the map, and this term sees it
  // as that cell's whole texture gone. Blind to the level, like the imprint term.
  double grain_weight = 0.0;
  // Relighting from the capture camera, compared in linear clamped radiance (what a viewer
  // sees; the log loss above is blind to errors in bright highlights). 0 configs: none.
  int capture_view_configs = 0;
  double capture_view_weight = 0.0;
};

// One lighting configuration for every sample of a batch ([B,3] each).
struct LossScene {
  Light light;
  Camera camera;
};

// Fresh random configurations for a batch: diffuse ones first, then specular ones (the
// capture-view ones are drawn by training_loss).
std::vector<LossScene> sample_loss_scenes(int64_t batch, const RenderingLossOptions& options,
                                          at::Generator& gen, const at::TensorOptions& tensor);

// Capture-camera views under random point lights (see RenderingLossOptions).
std::vector<LossScene> sample_capture_view_scenes(int64_t batch, int configs, at::Generator& gen,
                                                  const at::TensorOptions& tensor);

// The rendering loss's measure of radiance (or albedo): log(r + 0.01).
at::Tensor log_radiance(const at::Tensor& r);

// Renders maps under every scene: [B, scenes, 3, H, W].
at::Tensor render_scenes(const Svbrdf& maps, const std::vector<LossScene>& scenes);

// The rendering term alone, for given scenes (scalar tensor).
at::Tensor rendering_loss(const Svbrdf& prediction, const Svbrdf& target,
                          const std::vector<LossScene>& scenes);
// The imprint term alone (scalar tensor; see imprint_weight). Blind to the level: zero for a
// roughness off by a constant, and near zero for a diffuse off by a factor per channel (only
// the log's small offset sees it).
constexpr int64_t kImprintCells = 16;
at::Tensor imprint_loss(const Svbrdf& prediction, const Svbrdf& target);
// The grain term alone (scalar tensor; see grain_weight): zero for a diffuse off by a factor
// per channel, up to the log's small offset.
at::Tensor grain_loss(const Svbrdf& prediction, const Svbrdf& target);
// The map L1 term alone (scalar tensor).
at::Tensor map_l1_loss(const Svbrdf& prediction, const Svbrdf& target);

// The training loss: rendering term under fresh scenes + map_weight * map term, plus the
// optional normal, diffuse, specular, imprint, grain and capture-view terms.
at::Tensor training_loss(const Svbrdf& prediction, const Svbrdf& target,
                         const RenderingLossOptions& options, at::Generator& gen);

}  // namespace flashmat
