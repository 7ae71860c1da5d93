// Capture-time refinement (issue 15, EXPERIMENTAL: measured by `flashmat-eval --refine`, not
// used by captures; docs/refinement.md has the measurements): the network's maps checked
// against the photo they came from, using what is known exactly about a capture (a
// fronto-parallel camera, the flash beside the lens, the training field of view; render.h).
//
// What it does today is one physically informed hypothesis test, aimed at the network's
// failure on glossy dielectrics (a dark hole in the diffuse under a bright, tinted specular):
//   1. only a network read that looks like that failure (mean specular luminance at least
//      metal_read_specular, diffuse centre/ring at most hole_ratio) is questioned; any other
//      read is returned unchanged;
//   2. under the flash, radiance = diffuse * A + S, with A and S rendered from the normal,
//      roughness and specular; so for a given lobe the photo implies the diffuse pixel by
//      pixel. The exposure of each hypothesis is fitted far from the highlight against the
//      network's diffuse there, which keeps the network's guess of the absolute albedo (the
//      photo cannot tell albedo from exposure);
//   3. the dielectric hypothesis: grey specular 0.04 and one finish roughness, searched on a
//      log grid then by golden section. Real materials are stationary, so the implied diffuse
//      should not change with the distance to the highlight: the score is the variance of its
//      ring means, each pixel weighted by the diffuse's share of its radiance (where the lobe
//      outshines the diffuse the implied diffuse is noise). The dielectric replaces the
//      network's lobe when it scores better, and the network's diffuse gets the radial gain
//      that the implied diffuse asks for (it fills the hole; a clipped core takes the level
//      of the first ring outside it).
// Normals stay the network's: under a co-located flash a tilt changes the diffuse shading by
// 1 - cos(tilt), below a photo's noise for the tilts of real materials.
//
// Thread safety: pure functions of their arguments; concurrent calls are safe.
// Errors: Error(kInvalidArgument) when the photos do not match the maps.
#pragma once

#include <array>
#include <vector>

#include <ATen/ATen.h>

#include "flashmat/maps/svbrdf.h"
#include "flashmat/render/render.h"

namespace flashmat {

struct RefineOptions {
  // Pixels with any channel at or above this (linear, 1 = clipped) are masked out: phones
  // roll the highlight off before clipping.
  double clip_level = 0.9;
  // The dielectric is tried only against a network read that looks like its failure on
  // glossy dielectrics: a metal (mean specular luminance at least this) with a hole in the
  // diffuse under the highlight (centre over ring at most this).
  double metal_read_specular = 0.1;
  double hole_ratio = 0.8;
  // Finish roughnesses tried for the dielectric: log-spaced over [min, max], then
  // golden-section steps between the best candidate's neighbours.
  int roughness_candidates = 16;
  double min_roughness = 0.05, max_roughness = 0.9;
  int roughness_search_steps = 6;
  bool estimate_flash = true;  // locate the flash from the highlight (else at the lens)
};

// What the refinement did, per photo.
struct RefineReport {
  std::array<double, 3> exposure{1, 1, 1};  // photo over the chosen maps' render, per channel
  double flash_x = 0, flash_y = 0;          // flash position used (plane units)
  double network_specular = 0;              // the network's mean specular luminance
  double network_hole = 1;                  // the network's diffuse centre over ring
  bool dielectric = false;                  // the dielectric hypothesis replaced the network's
  double finish_roughness = 0;              // its roughness
  double network_score = 0, dielectric_score = 0;  // stationarity (lower: flatter; 0 untried)
  double photo_error_before = 0;  // log-space L1 to the photo on unmasked pixels, network maps
  double photo_error_after = 0;   // the same for the returned maps
  double masked_share = 0;        // share of pixels masked as clipped
  double milliseconds = 0;
};

// The capture scene of a photo [1,3,H,W] (linear): the flash placed at its highlight's centre
// (a phone's flash sits up to kMaxFlashOffset from the lens), or at the lens when the photo
// shows no clear highlight.
FlashGeometry flash_geometry_of(const at::Tensor& photo);

// Per-channel exposure [1,3,1,1] of a photo [1,3,H,W] over a render of the same scene: the
// median ratio over the pixels where `mask` [1,1,H,W] is set and neither image is black (1
// for a channel with fewer than 16 such pixels). No gradient flows through it.
at::Tensor photo_exposure(const at::Tensor& photo, const at::Tensor& render, const at::Tensor& mask);

// Refined maps for photos [B,3,H,W] (linear, what the network saw) and the network's maps for
// them (same B, H, W). Reports one RefineReport per photo through `reports` when non-null.
Svbrdf refine_maps(const Svbrdf& predicted, const at::Tensor& photos,
                   const RefineOptions& options = {},
                   std::vector<RefineReport>* reports = nullptr);

}  // namespace flashmat
