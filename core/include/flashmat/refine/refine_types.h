// The capture-time refinement's options and report as plain values (refine.h runs it), so
// that torch-free code (the capture pipeline's reporting, capture.h) can describe a refinement.
//
// Thread safety: plain values.
#pragma once

#include <array>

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
  double finish_roughness = 0;              // the best dielectric's roughness (0 untried)
  int renders = 0;  // dielectric hypotheses rendered (0: the network's read was not questioned)
  double network_score = 0, dielectric_score = 0;  // stationarity (lower: flatter; 0 untried)
  double photo_error_before = 0;  // log-space L1 to the photo on unmasked pixels, network maps
  double photo_error_after = 0;   // the same for the returned maps
  double masked_share = 0;        // share of pixels masked as clipped
  double milliseconds = 0;
};

}  // namespace flashmat
