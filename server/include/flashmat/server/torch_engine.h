// The real capture engine over flashmat::Predictor (inference) and flashmat::render
// (previews and re-renders). Declared torch-free; defined in server/torch/torch_engine.cpp,
// the only server file that includes torch, in the flashmat_engine_torch library (built when
// the core's nn module is; FLASHMAT_HAS_TORCH_ENGINE is then defined for its users).
#pragma once

#include <memory>
#include <string>

#include "flashmat/base/symmetries.h"
#include "flashmat/server/engine.h"

namespace flashmat::server {

struct TorchEngineOptions {
  std::string model_path;        // empty: the default model
  bool allow_untrained = false;  // no weights found: a seeded untrained network, trained()=false
  int threads = 1;               // intra-op threads (set once for the process)
  std::string device = "cpu";
  bool bf16 = true;
  int symmetries = kDefaultSymmetries;  // PredictorOptions::symmetries
  int64_t max_pixels = kDefaultMaxPixels;
};

// Loads the model; throws flashmat::Error (kBadWeights, kIoError, kUnsupported) on failure.
std::unique_ptr<CaptureEngine> make_torch_engine(const TorchEngineOptions& options);

}  // namespace flashmat::server
