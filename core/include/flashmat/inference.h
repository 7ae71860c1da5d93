// Inference: one call from a prepared photo to an SVBRDF, with timings per stage. A loaded
// `Predictor` is safe for concurrent calls from several threads without external locking (the
// module is never mutated after loading and autograd is off inside `predict`).
#pragma once

#include <memory>
#include <string>

#include <ATen/ATen.h>

#include "flashmat/photo.h"
#include "flashmat/svbrdf.h"

namespace flashmat {

struct PredictorOptions {
  std::string model_path;    // safetensors file; empty = the default model (models/)
  bool allow_untrained = false;  // no weights file found: run a seeded untrained network
  int threads = 0;           // intra-op threads; 0 = all cores
  bool bf16 = true;          // bf16 autocast on CPU where it keeps accuracy
  std::string device = "cpu";  // "cpu" or "cuda"
};

struct StageTimings {
  double prepare_ms = 0;    // decode + crop + resize (when given bytes)
  double inference_ms = 0;  // network forward
  double decode_ms = 0;     // output decoding to maps
  double total_ms = 0;
};

struct Prediction {
  Svbrdf maps;        // batch 1, on CPU, at the input's resolution
  at::Tensor input;   // [1,3,H,W] linear input the network saw
  PhotoInfo photo;    // when predicted from bytes
  StageTimings timings;
};

class Predictor {
 public:
  virtual ~Predictor() = default;
  static std::unique_ptr<Predictor> load(const PredictorOptions& options);

  // From a linear image [1,3,H,W] in [0,1] (H, W multiples of the network's stride).
  virtual Prediction predict(const at::Tensor& linear_input) const = 0;
  // From photo bytes: prepare_photo then predict. Throws flashmat::Error on bad input.
  virtual Prediction predict_photo(const std::vector<uint8_t>& bytes,
                                   const PhotoOptions& photo_options) const = 0;

  virtual bool trained() const = 0;           // false for an untrained fallback network
  virtual std::string description() const = 0;  // model name, width, steps, source file
};

// cv::Mat CV_32FC3 RGB linear -> [1,3,H,W] float tensor (copy).
at::Tensor image_to_tensor(const cv::Mat& rgb_linear);

}  // namespace flashmat
