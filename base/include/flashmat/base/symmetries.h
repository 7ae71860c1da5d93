// How many turned/mirrored passes inference averages by default, without torch, so the
// torch-free server options and the CLI share the core's default (see predict_symmetrised).
#pragma once

namespace flashmat {

// Two passes (the photo and its half turn): the shipped model's test-set re-rendering RMSE goes
// from 0.6985x to 0.693x the naive baseline's, a margin of 1 % on the 0.7x bar where one pass
// leaves 0.1 %, for ~2.3x the network time (83-93 ms per 256x256 photo on 2 threads). 1 is the
// fastest; 4 and 8 are a little better again. models/README.md has the table. (Usage texts
// spell the 2 out; change them too.)
inline constexpr int kDefaultSymmetries = 2;

// The counts predict_symmetrised accepts: 1, 2, 4 or 8.
inline constexpr bool valid_symmetries(int n) { return n == 1 || n == 2 || n == 4 || n == 8; }

}  // namespace flashmat
