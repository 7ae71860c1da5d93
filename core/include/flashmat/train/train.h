// Training: the paper's optimisation (batch 8, Adam lr 2e-5, beta1 0.5, rendering loss) over
// batches from the procedural generator (synth.h), drawn on the fly, or from a folder in the
// paper's dataset format (map_io.h), with random crops to the training resolution.
//
// A run lives in one output folder:
//   checkpoint.pt      model, Adam state, step and every RNG stream, written atomically every
//                      `checkpoint_minutes`, on a stop request and at the end; a run with the
//                      same folder resumes from it exactly (same batches, same dropout masks)
//   log.csv            step, train loss (mean since the previous row), validation loss,
//                      samples/s, elapsed seconds
//   loss.png           train and validation loss against the step
//   model.safetensors  the final weights with metadata (weights.h), on completion
// Validation uses a fixed procedural set drawn with its own seed (never a training seed), from
// the run's generator version, and fixed loss configurations, so the curve is comparable
// across evaluations and resumes (and across runs only on the same version).
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <ostream>
#include <string>

#include <ATen/ATen.h>

#include "flashmat/model/network.h"
#include "flashmat/model/weights.h"
#include "flashmat/synth/synth.h"
#include "flashmat/train/loss.h"

namespace flashmat {

// Seeds of the held-out procedural sets; training refuses them as its own seed.
constexpr uint64_t kValidationSeed = 0x5A11DA7Eull;  // train-time validation
constexpr uint64_t kTestSeed = 0x7E57C0DEull;        // flashmat-eval's default test set

// The training loss (RenderingLossOptions): the paper's rendering loss; "mixed", the
// rendering loss + 0.1 map L1; "relit", mixed + 1.0 normal L1 + linear capture-view
// relighting L1 under 3 lights.
enum class TrainLoss { kPaper, kMixed, kRelit };
// "paper", "mixed", "relit" (--loss, and the weights' metadata).
const char* train_loss_name(TrainLoss loss);
// The loss of that name; throws Error(kInvalidArgument) naming the three otherwise.
TrainLoss parse_train_loss(const std::string& name);

struct TrainOptions {
  // Data
  std::string dataset_dir;   // paper-format PNG folder; empty = on-the-fly procedural data
  // Generator settings (its size is set to `resolution`); the weights' metadata records its
  // version as "flashmat-synth/N".
  SynthConfig synth;
  // Share of the finishable main materials given a glossy finish in the training batches only
  // (SynthConfig::gloss_probability; negative: the version's own). The validation set keeps
  // the version's mix, so that validation losses still compare across runs.
  double training_gloss_share = -1;
  int64_t resolution = 256;  // training crop side; a multiple of the network's stride
  // Model and optimisation
  NetworkConfig network;
  int64_t batch = 8;
  double learning_rate = 2e-5;
  // Cosine decay from learning_rate at step 0 to this at `steps`; < 0 keeps it constant. The
  // rate is set every step, so a resumed run follows the command line, not the checkpoint.
  double final_learning_rate = -1;
  int64_t decay_steps = 0;  // length of that decay; 0 = `steps`
  // Start from these weights (a fine-tuning stage) instead of a fresh initialisation; ignored
  // when a checkpoint is resumed. The network config must match, or differ only by a larger
  // width: the weights are then widened into the same function (widen.h).
  std::string init_weights;
  double beta1 = 0.5;
  int64_t steps = 400000;      // total steps, including those of a resumed run
  // Wall-clock budget in minutes (0 = none), counted across resumes: when reached the run ends
  // as if `steps` were done (weights exported), so candidates can be compared at equal time.
  double max_minutes = 0;
  TrainLoss loss = TrainLoss::kPaper;
  // Extra L1 on the unit normals (RenderingLossOptions::normal_weight); < 0 keeps the loss's
  // own (0, or 1.0 for kRelit).
  double normal_weight = -1;
  // Extra L1 on the log diffuse and log specular maps (RenderingLossOptions); 0 = none.
  double diffuse_weight = 0;
  double specular_weight = 0;
  // The imprint term's weight (RenderingLossOptions::imprint_weight); 0 = none.
  double imprint_weight = 0;
  // The grain term's weight (RenderingLossOptions::grain_weight); 0 = none.
  double grain_weight = 0;
  static constexpr double kMaxTermWeight = 100;  // upper bound of the extra weights above
  bool bf16 = false;           // CPU bf16 autocast for the network (the loss stays float32)
  std::string device = "cpu";  // "cpu" or "cuda"
  int threads = 0;             // intra-op threads; 0 = leave torch's default
  uint64_t seed = 1;           // weights, data and loss configurations
  // Bookkeeping
  std::string output_dir = "runs/train";
  double checkpoint_minutes = 15;
  int64_t log_every = 50;     // steps per CSV row and status line
  int64_t eval_every = 1000;  // steps between validation evaluations (and at the end)
  int64_t eval_samples = 32;  // size of the fixed validation set
  bool resume = true;         // continue from output_dir/checkpoint.pt when present
  WeightsDtype export_dtype = WeightsDtype::kF16;
  std::string description;  // free text stored with the final weights (e.g. the command)

  // Throws Error(kInvalidArgument) naming the offending field.
  void validate() const;
};

struct TrainResult {
  int64_t start_step = 0;       // > 0 when resumed
  int64_t steps = 0;            // last completed step
  double last_train_loss = 0;   // mean over the last logging window
  double validation_loss = -1;  // last validation, -1 when none ran
  bool interrupted = false;     // stopped by the stop flag before `steps`
  bool out_of_time = false;     // ended by max_minutes before `steps` (still exported)
  std::string model_path;       // exported weights, empty when interrupted
};

// Runs (or resumes) training. Progress goes to `log` (a progress bar and a status line every
// log_every steps). `stop`, when given, is polled once per step (a SIGINT handler sets it):
// the run writes a checkpoint and returns early. Throws flashmat::Error on bad options, an
// unreadable dataset, or a checkpoint that belongs to a different network.
TrainResult train(const TrainOptions& options, std::ostream& log,
                  const std::atomic<bool>* stop = nullptr);

// Where training batches come from. `next` draws `batch` samples with `gen`.
class BatchSource {
 public:
  virtual ~BatchSource() = default;
  virtual SynthesisBatch next(int64_t batch, at::Generator& gen) const = 0;
  virtual std::string describe() const = 0;
};

// Procedural: a Synthesizer at `resolution`.
std::unique_ptr<BatchSource> make_procedural_source(SynthConfig config, int64_t resolution);
// A dataset folder: uniformly drawn samples, randomly cropped to `resolution` (the paper
// stores 288-pixel tiles and crops 256). Throws kIoError for a missing or empty folder and
// kInvalidArgument when the tiles are smaller than `resolution`.
std::unique_ptr<BatchSource> make_dataset_source(const std::string& dir, int64_t resolution);

// Draws a loss curve: x = step, y = loss (log scale), train in blue, validation in red, with
// axes, ticks and labels. Either series may be empty. Writes a PNG; throws kIoError.
void plot_loss_curves(const std::string& path, const std::vector<std::pair<double, double>>& train,
                      const std::vector<std::pair<double, double>>& validation);

}  // namespace flashmat
