// Inference: one call from a prepared photo to an SVBRDF, with timings per stage. A loaded
// `Predictor` is safe for concurrent calls from several threads without external locking (the
// module is never mutated after loading and autograd is off inside `predict`).
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <ATen/ATen.h>

#include "flashmat/base/symmetries.h"
#include "flashmat/maps/svbrdf.h"
#include "flashmat/model/network.h"
#include "flashmat/photo/photo.h"
#include "flashmat/refine/refine.h"
#include "flashmat/refine/upsample.h"

namespace flashmat {

struct PredictorOptions {
  std::string model_path;        // safetensors file; empty = the default model (models/)
  bool allow_untrained = false;  // no weights file found: run a seeded untrained network
  int threads = 0;               // intra-op threads (process-wide); 0 = leave as is
  bool bf16 = true;              // bf16 autocast on CPU, where native (cpu_has_native_bf16)
  std::string device = "cpu";    // "cpu" or "cuda"
  // Width of the untrained fallback network: it only exercises the pipeline, so keep it cheap.
  double untrained_width = 0.25;
  uint64_t untrained_seed = 0;  // initialisation seed of the untrained fallback
  // Keep freed memory mapped (glibc: no mmap for large blocks, no trimming; process-wide).
  // A forward pass allocates ~1 GB of activations; returning it to the kernel after every call
  // makes the next call fault every page in again, which costs more than the convolutions.
  bool keep_memory = true;
  // Forward passes averaged over rotations and mirror images of the photo (1, 2, 4 or 8; see
  // predict_symmetrised and kDefaultSymmetries).
  int symmetries = kDefaultSymmetries;
  // The side the network runs at for larger square photos (whose side is a multiple of it):
  // their maps are upsampled guided by the photo (upsample.h). 0: run at the photo's side.
  int64_t network_resolution = kNetworkResolution;
};

struct StageTimings {
  double prepare_ms = 0;    // decode + crop + resize (when given bytes)
  double inference_ms = 0;  // network forward
  double decode_ms = 0;     // output decoding to maps
  double refine_ms = 0;     // the capture-time refinement, when asked for (refine.h)
  double upsample_ms = 0;   // high-resolution captures: the photo-guided upsampling
  double total_ms = 0;
};

struct Prediction {
  Svbrdf maps;       // batch 1, on CPU, at the input's resolution
  at::Tensor input;  // [1,3,H,W] linear input the network saw
  PhotoInfo photo;   // when predicted from bytes
  StageTimings timings;
  std::optional<RefineReport> refinement;  // when `refine` asked for it
};

class Predictor {
 public:
  virtual ~Predictor() = default;
  static std::unique_ptr<Predictor> load(const PredictorOptions& options);

  // From a linear image [1,3,H,W] in [0,1] (H, W multiples of the network's stride). A square
  // image larger than PredictorOptions::network_resolution is reduced to it for the network
  // and the maps upsampled to the image's side; `input` is then the full image.
  // `symmetries` passes for this call (1, 2, 4, 8); 0 = PredictorOptions::symmetries.
  // `refine` > 0: the network's maps are refined against the photo at the network's
  // resolution, before any upsampling, with at most that many renders
  // (refine_options_for_renders; outside 3-64, Error(kInvalidArgument)), one photo at a
  // time (batch 1); 0: not refined.
  virtual Prediction predict(const at::Tensor& linear_input, int symmetries = 0,
                             int refine = 0) const = 0;
  // From photo bytes: prepare_photo then predict. Throws flashmat::Error on bad input.
  virtual Prediction predict_photo(const std::vector<uint8_t>& bytes,
                                   const PhotoOptions& photo_options, int symmetries = 0,
                                   int refine = 0) const = 0;

  virtual bool trained() const = 0;             // false for an untrained fallback network
  virtual std::string description() const = 0;  // model name, width, steps, source file

  // Monte Carlo dropout (extension): `samples` forward passes with the training dropout on,
  // returning the mean prediction in `maps` and the per-pixel standard deviation of the
  // samples in [0,1] map units (normal as (n+1)/2), averaged over the 10 channels, in
  // `uncertainty` [1,1,H,W]. samples must be in [2, 64]; throws Error(kInvalidArgument).
  // Dropout masks come from torch's global generator (seed it with at::manual_seed).
  virtual Prediction predict_with_uncertainty(const at::Tensor& linear_input, int samples,
                                              at::Tensor* uncertainty) const = 0;
  // Stride the input sides must be multiples of (2^depth; 256 for the paper's network).
  virtual int64_t input_stride() const = 0;
};

// The dihedral codes (see apply_dihedral) used for `symmetries` passes: 1 identity, 2 adds the
// half turn, 4 the quarter turns, 8 also every mirror image. Throws for any other count.
std::vector<int> symmetry_codes(int symmetries);

// The network's maps for linear photos [B,3,H,W], averaged over `symmetries` transforms of the
// photo: the flash sits at the photo's centre, so a turned or mirrored photo is a photo of the
// turned material. Each prediction is transformed back (normals with it) and the maps are
// averaged, normals renormalised, edge texels mended (mend_edge_texels). Costs `symmetries`
// forward passes; no gradients.
Svbrdf predict_symmetrised(const UNet& net, const at::Tensor& photos, int symmetries, bool bf16,
                           bool dropout = false);

// cv::Mat CV_32FC3 RGB linear -> [1,3,H,W] float tensor (copy).
at::Tensor image_to_tensor(const cv::Mat& rgb_linear);

}  // namespace flashmat
