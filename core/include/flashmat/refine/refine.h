// Capture-time refinement (issue 15, EXPERIMENTAL: measured by `flashmat-eval --refine`; a
// capture runs it only when asked, with the `refine` parameter; docs/refinement.md has the
// measurements): the network's maps checked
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
#include "flashmat/refine/refine_types.h"
#include "flashmat/render/render.h"

namespace flashmat {

// Options whose dielectric search renders at most `renders` hypotheses: a grid of
// min(renders, 16) roughnesses, then golden-section steps of 2 renders each with the rest.
// RefineOptions' defaults are 28 renders. Throws Error(kInvalidArgument) outside
// kMinRefineRenders..kMaxRefineRenders (base refine_budget.h).
RefineOptions refine_options_for_renders(int renders);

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
