// The capture-time refinement's render budget (the API's `refine`, core refine.h), without
// torch, so that proto's validation and core's search share one range.
#pragma once

namespace flashmat {

// Renders the dielectric search may spend: at least the 3 points of its roughness grid, at
// most 64 (a 16-point grid and 24 golden-section steps). 0 turns the refinement off.
inline constexpr int kMinRefineRenders = 3;
inline constexpr int kMaxRefineRenders = 64;

}  // namespace flashmat
