// Fine-tuning the network on the photo it is asked about (issue 15, EXPERIMENTAL: measured by
// `flashmat-eval --finetune`, not used by captures). A few Adam steps on the network's own
// weights so that its maps, rendered under the capture flash (render.h, the flash placed at
// the photo's highlight by refine.h flash_geometry_of), reproduce the photo in log space,
// with clipped pixels masked out and the exposure free per channel (the median log ratio,
// not a gradient path: one photo cannot tell albedo from exposure). The network's structure is
// the regulariser, with an L1 pull of the maps toward its first answer.
//
// Thread safety: mutates `net` during a call and restores its weights before returning; do
// not share `net` with concurrent callers.
#pragma once

#include <vector>

#include <ATen/ATen.h>

#include "flashmat/maps/svbrdf.h"
#include "flashmat/model/network.h"

namespace flashmat {

struct FinetuneOptions {
  int steps = 8;                  // Adam steps per photo; 0 returns the network's maps
  double learning_rate = 2e-5;    // Adam, beta1 0.5 as in training
  double prior_weight = 1.0;      // L1 of the maps' [0,1] planes to the network's first maps
  double clip_level = 0.9;        // pixels with a channel at or above this are masked out
  bool bf16 = false;              // CPU bf16 autocast for the network
  int symmetries = 1;             // passes averaged for the final maps (inference.h)
};

// What fine-tuning did, per photo.
struct FinetuneReport {
  double photo_error_before = 0;  // masked log-space L1 to the photo, exposure fitted
  double photo_error_after = 0;   // the same after the last step
};

// Maps for photos [B,3,H,W] (linear), each from the network fine-tuned on that photo alone.
Svbrdf finetune_on_photos(UNet& net, const at::Tensor& photos, const FinetuneOptions& options,
                          std::vector<FinetuneReport>* reports = nullptr);

}  // namespace flashmat
