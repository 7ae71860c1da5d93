// The capture pipeline's shared steps, between core and the programs that capture (the
// server's engines and the offline `flashmat capture`), so that both turn the same request
// into the same photo preparation and report it alike. Torch-free: core's photo module and
// proto only. The render scenes are in previews.h.
//
// Contract: pure functions, thread-safe; no errors of their own.
#pragma once

#include <cstdint>

#include "flashmat/photo/photo.h"
#include "flashmat/proto/api.h"
#include "flashmat/refine/refine_types.h"

namespace flashmat::capture {

// How to prepare the photo for a capture's parameters, refusing photos that declare more
// than `max_pixels`.
PhotoOptions photo_options(const proto::CaptureParams& params,
                           int64_t max_pixels = kDefaultMaxPixels);

// What preparing the photo found, as the API reports it.
proto::PhotoSummary summarize(const PhotoInfo& info);

// What the capture-time refinement did, as the API reports it; `budget` is the capture's
// refine parameter.
proto::RefinementReport summarize(const RefineReport& report, int budget);

}  // namespace flashmat::capture
