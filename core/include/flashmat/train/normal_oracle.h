// How much of a material's relief one flash photo can show at all: an oracle that is given
// the true diffuse, specular and roughness and the ideal photo (the capture flash at the
// lens, linear, unclipped, noiseless) and fits only a height field to it. Its normals are an
// upper bound on what any method gets from that photo: a network must also infer the other
// maps and sees a real phone's photo. Under a flash beside the lens a texel's shading fixes
// only its tilt towards the flash's foot point, and only to first order where the flash
// reaches the surface obliquely (off the centre of the frame); tilt across that direction
// changes nothing, and near the centre only the tilt's square shows.
//
// The fit: heights h = sum of 5 pyramid levels (full, 1/2, ..., 1/16 resolution, upsampled
// bilinearly), so coarse shape moves as fast as fine detail; normals from h by the
// generator's own central differences (noise.h height_to_normal); Adam on L1 between
// log(render + 0.01) and log(photo + 0.01), the rendering loss's measure; cosine decay.
// Starts flat, so of all heights that explain the photo equally it ends near the flattest.
//
// Not thread-safe across calls sharing tensors; otherwise pure. Sets without ground truth
// throw Error(kInvalidArgument).
#pragma once

#include <array>
#include <optional>
#include <vector>

#include "flashmat/maps/svbrdf.h"
#include "flashmat/train/eval.h"

namespace flashmat {

struct NormalOracleOptions {
  int steps = 300;              // Adam steps per batch; 1-5000
  double learning_rate = 3e-4;  // on heights in plane units, per pyramid level
  int64_t batch = 8;
  // Also fit to a second ideal photo under this light (plane units, camera at (0, 0, 2.14)):
  // what a second shot with the light moved would add (evaluation_point_light's intensity).
  // None: the flash photo alone.
  std::optional<std::array<double, 3>> second_light;
};

// The set's true maps with their normals replaced by the oracle's, in set order.
Svbrdf normal_oracle_maps(const EvalSet& set, const NormalOracleOptions& options = {});

// Rows for metrics_markdown, each scored by evaluate() (their normal RMSE is the question;
// novel lights show what it costs), with the maps that scored them (same order): "flat normal
// (all else true)", "oracle: height fitted to the flash photo (all else true)", and with
// `second_light` "oracle: the same, and a second photo under an oblique light".
struct NormalObservability {
  NamedMetrics rows;
  std::vector<Svbrdf> maps;
};
NormalObservability normal_observability(const EvalSet& set,
                                         const NormalOracleOptions& options = {});

}  // namespace flashmat
