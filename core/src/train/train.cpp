// The training loop, checkpoints and logs; see train.h.
#include "flashmat/train/train.h"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <sstream>

#include <ATen/CPUGeneratorImpl.h>
#include <nlohmann/json.hpp>

#include "flashmat/base/error.h"
#include "flashmat/base/file_io.h"
#include "flashmat/base/memory.h"
#include "flashmat/base/progress.h"
#include "flashmat/model/weights.h"
#include "flashmat/train/widen.h"
#include "train_internal.h"

namespace flashmat {
namespace fs = std::filesystem;
namespace {

using Clock = std::chrono::steady_clock;

void require(bool ok, const std::string& what) {
  if (!ok) throw Error(ErrorCode::kInvalidArgument, "train: " + what);
}

uint64_t stream_seed(uint64_t seed, uint64_t stream) {  // splitmix64
  uint64_t z = seed + 0x9e3779b97f4a7c15ull * (stream + 1);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

at::Tensor generator_state(at::Generator& gen) {
  std::lock_guard<std::mutex> lock(gen.mutex());
  return gen.get_state();
}
void set_generator_state(at::Generator& gen, const at::Tensor& state) {
  std::lock_guard<std::mutex> lock(gen.mutex());
  gen.set_state(state);
}

struct CsvRow {
  int64_t step;
  double train, val, rate, elapsed;  // val < 0: none
};

std::vector<CsvRow> read_log(const fs::path& path, int64_t up_to_step) {
  std::vector<CsvRow> rows;
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);  // header
  while (std::getline(in, line)) {
    CsvRow r{};
    std::istringstream s(line);
    std::string field;
    std::vector<std::string> f;
    while (std::getline(s, field, ',')) f.push_back(field);
    if (f.size() < 5) continue;
    try {
      r.step = std::stoll(f[0]);
      r.train = f[1].empty() ? -1 : std::stod(f[1]);
      r.val = f[2].empty() ? -1 : std::stod(f[2]);
      r.rate = std::stod(f[3]);
      r.elapsed = std::stod(f[4]);
    } catch (const std::exception&) {
      continue;
    }
    if (r.step <= up_to_step) rows.push_back(r);
  }
  return rows;
}

void write_log(const fs::path& path, const std::vector<CsvRow>& rows) {
  std::string text = "step,train_loss,val_loss,samples_per_second,elapsed_seconds\n";
  char buf[160];
  for (const auto& r : rows) {
    std::string train = r.train >= 0 ? std::to_string(r.train) : "";
    std::string val = r.val >= 0 ? std::to_string(r.val) : "";
    std::snprintf(buf, sizeof buf, "%lld,%s,%s,%.3f,%.1f\n", static_cast<long long>(r.step),
                  train.c_str(), val.c_str(), r.rate, r.elapsed);
    text += buf;
  }
  write_file_atomic(path.string(), text);
}

void plot_log(const fs::path& path, const std::vector<CsvRow>& rows) {
  std::vector<std::pair<double, double>> train, val;
  for (const auto& r : rows) {
    if (r.train >= 0) train.emplace_back(double(r.step), r.train);
    if (r.val >= 0) val.emplace_back(double(r.step), r.val);
  }
  plot_loss_curves(path.string(), train, val);
}

}  // namespace

const char* train_loss_name(TrainLoss loss) {
  switch (loss) {
    case TrainLoss::kPaper: return "paper";
    case TrainLoss::kMixed: return "mixed";
    case TrainLoss::kRelit: return "relit";
  }
  return "paper";
}

TrainLoss parse_train_loss(const std::string& name) {
  for (TrainLoss l : {TrainLoss::kPaper, TrainLoss::kMixed, TrainLoss::kRelit})
    if (name == train_loss_name(l)) return l;
  throw Error(ErrorCode::kInvalidArgument,
              "train: loss must be \"paper\", \"mixed\" or \"relit\", got \"" + name + "\"");
}

void TrainOptions::validate() const {
  require(resolution >= 16 && resolution <= 2048, "resolution must be in [16, 2048]");
  network.validate();
  require(resolution % network.stride() == 0,
          "resolution " + std::to_string(resolution) + " is not a multiple of the network stride " +
              std::to_string(network.stride()) + " (depth " + std::to_string(network.depth) + ")");
  require(batch >= 1 && batch <= 1024, "batch must be in [1, 1024]");
  require(learning_rate > 0 && learning_rate < 1, "learning rate must be in (0, 1)");
  require(beta1 >= 0 && beta1 < 1, "beta1 must be in [0, 1)");
  require(steps >= 1, "steps must be >= 1");
  require(max_minutes >= 0, "max minutes must be >= 0");
  const std::string max_weight = std::to_string(int(kMaxTermWeight));
  require(normal_weight <= kMaxTermWeight,
          "normal weight must be at most " + max_weight + " (negative: the loss's own)");
  require(diffuse_weight >= 0 && diffuse_weight <= kMaxTermWeight && specular_weight >= 0 &&
              specular_weight <= kMaxTermWeight,
          "diffuse and specular weights must be in [0, " + max_weight + "]");
  require(imprint_weight >= 0 && imprint_weight <= kMaxTermWeight,
          "imprint weight must be in [0, " + max_weight + "]");
  require(grain_weight >= 0 && grain_weight <= kMaxTermWeight,
          "grain weight must be in [0, " + max_weight + "]");
  require(dataset_dir.empty() || synth.version == kGeneratorVersion,
          "a generator version applies to procedural data, not to a dataset folder");
  require(final_learning_rate < learning_rate, "final learning rate must be below the rate");
  require(decay_steps >= 0, "decay steps must be >= 0");
  require(device == "cpu" || device.rfind("cuda", 0) == 0, "device must be cpu or cuda");
  require(threads >= 0, "threads must be >= 0");
  require(seed != kValidationSeed && seed != kTestSeed,
          "the seed is reserved for the held-out validation and test sets");
  require(checkpoint_minutes > 0, "checkpoint interval must be positive");
  require(log_every >= 1 && eval_every >= 1, "log and eval intervals must be >= 1");
  require(eval_samples >= 0 && eval_samples <= 10000, "eval samples must be in [0, 10000]");
  require(!output_dir.empty(), "output folder must be given");
  require(training_gloss_share <= 1, "training gloss share must be at most 1");
  require(training_gloss_share < 0 || dataset_dir.empty(),
          "a training gloss share applies to procedural data, not to a dataset folder");
}

namespace {

// What the --loss name means in loss weights, and --normal-weight over it.
RenderingLossOptions loss_options_for(const TrainOptions& options) {
  RenderingLossOptions o;
  if (options.loss != TrainLoss::kPaper) o.map_weight = 0.1;
  if (options.loss == TrainLoss::kRelit) {
    o.normal_weight = 1.0;
    o.capture_view_configs = 3;
    o.capture_view_weight = 1.0;
  }
  if (options.normal_weight >= 0) o.normal_weight = options.normal_weight;
  o.diffuse_weight = options.diffuse_weight;
  o.specular_weight = options.specular_weight;
  o.imprint_weight = options.imprint_weight;
  o.grain_weight = options.grain_weight;
  return o;
}

// Constant, or a cosine from the rate to the final rate over the decay steps.
double learning_rate_at(const TrainOptions& options, int64_t step) {
  if (options.final_learning_rate < 0) return options.learning_rate;
  const int64_t length = options.decay_steps > 0 ? options.decay_steps : options.steps;
  const double t = std::min(1.0, double(step) / double(length));
  return options.final_learning_rate +
         (options.learning_rate - options.final_learning_rate) * 0.5 * (1 + std::cos(M_PI * t));
}

// One run from setup to export: the network and its optimiser, the three random streams,
// the log and the checkpoint. train() is its step loop.
class TrainingRun {
 public:
  TrainingRun(const TrainOptions& options, std::ostream& log)
      : o_(options),
        log_(log),
        device_(options.device),
        dir_(options.output_dir),
        net_(options.network),
        adam_(net_->parameters(), torch::optim::AdamOptions(options.learning_rate)
                                      .betas({options.beta1, 0.999})
                                      .eps(1e-8)),
        data_gen_(make_cpu_generator(stream_seed(options.seed, 1))),
        loss_gen_(make_cpu_generator(stream_seed(options.seed, 2))),
        dropout_gen_(at::detail::getDefaultCPUGenerator()),  // at::dropout's source
        loss_options_(loss_options_for(options)) {
    SynthConfig synth = o_.synth;
    synth.size = o_.resolution;
    synth.device = "cpu";  // drawn on the CPU from CPU generators; moved to the device below
    SynthConfig training_synth = synth;
    if (o_.training_gloss_share >= 0) training_synth.gloss_probability = o_.training_gloss_share;
    source_ = o_.dataset_dir.empty() ? make_procedural_source(training_synth, o_.resolution)
                                     : make_dataset_source(o_.dataset_dir, o_.resolution);
    set_generator_state(dropout_gen_, make_cpu_generator(stream_seed(o_.seed, 3)).get_state());
    // Adam holds the parameters themselves: initialising and moving them in place keeps it valid.
    net_->initialize(stream_seed(o_.seed, 0));
    net_->to(device_);
    const bool resuming = o_.resume && fs::exists(checkpoint_path());
    if (!o_.init_weights.empty()) start_from_init(resuming);
    if (resuming) resume();
    rows_ = read_log(dir_ / "log.csv", result_.start_step);
    // A resumed run reports what its log already holds until it logs anew: one resumed only to
    // export (a spent --max-minutes) would otherwise record no validation in the weights.
    for (const auto& r : rows_) {
      if (r.train >= 0) result_.last_train_loss = r.train;
      if (r.val >= 0) result_.validation_loss = r.val;
    }
    validation_ = make_validation_set(synth, o_.eval_samples, kValidationSeed);
    step_ = result_.start_step;
    log_ << "training " << describe_network(o_.network) << " on " << source_->describe()
         << ", batch " << o_.batch << ", " << o_.steps << " steps, " << o_.device
         << (o_.bf16 ? (device_.is_cpu() && !cpu_has_native_bf16()
                            ? " float32 (bf16 asked for, but this CPU has no native bf16)"
                            : " bf16")
                     : "")
         << "\n";
    interactive_ = &log_ == &std::cerr && isatty(STDERR_FILENO);
    ProgressBar::Options bar{"train", "samples"};
    bar.interactive = interactive_ ? 1 : 0;
    bar_.emplace((o_.steps - result_.start_step) * o_.batch, log_, bar);
    start_ = last_checkpoint_ = window_start_ = Clock::now();
  }

  int64_t step_count() const { return step_; }
  TrainResult& result() { return result_; }
  double elapsed() const {
    return elapsed_before_ + std::chrono::duration<double>(Clock::now() - start_).count();
  }
  bool budget_spent() const { return o_.max_minutes > 0 && elapsed() >= o_.max_minutes * 60; }

  // One optimiser step on a fresh batch.
  void step() {
    SynthesisBatch batch = source_->next(o_.batch, data_gen_);
    const at::Tensor photo = batch.photo.to(device_);
    const Svbrdf target = batch.maps.to(at::TensorOptions(device_).dtype(at::kFloat));
    net_->train();
    at::Tensor encoded;
    {
      ScopedCpuAutocast autocast(o_.bf16 && device_.is_cpu());
      encoded = net_->forward_linear(photo);
    }
    at::Tensor loss = training_loss(decode_network(encoded), target, loss_options_, loss_gen_);
    for (auto& group : adam_.param_groups()) {
      static_cast<torch::optim::AdamOptions&>(group.options()).lr(learning_rate_at(o_, step_));
    }
    adam_.zero_grad();
    loss.backward();
    adam_.step();
    ++step_;
    window_loss_ += loss.item<double>();
    ++window_steps_;
    bar_->add(o_.batch);
  }

  // After a step: a log row every log_every steps, at validations and at the end.
  void log_if_due() {
    const bool last = step_ == o_.steps || budget_spent();
    const bool validate = validation_.size() > 0 && (step_ % o_.eval_every == 0 || last);
    if (step_ % o_.log_every != 0 && !validate && !last) return;
    CsvRow row{step_, window_loss_ / window_steps_, -1, 0, elapsed()};
    const double window_s = std::chrono::duration<double>(Clock::now() - window_start_).count();
    row.rate = window_s > 0 ? window_steps_ * o_.batch / window_s : 0;
    if (validate) {
      row.val = validation_loss(*net_, validation_, o_.bf16 && device_.is_cpu(), device_);
      result_.validation_loss = row.val;
    }
    result_.last_train_loss = row.train;
    rows_.push_back(row);
    write_log(dir_ / "log.csv", rows_);
    if (validate) plot_log(dir_ / "loss.png", rows_);
    char buf[200];
    std::snprintf(buf, sizeof buf, "step %lld loss %.4f%s %.2f samples/s",
                  static_cast<long long>(step_), row.train,
                  row.val >= 0 ? (" val " + std::to_string(row.val)).c_str() : "", row.rate);
    if (interactive_) log_ << "\r\x1b[K";  // over the progress bar's line
    log_ << buf << "\n";
    window_loss_ = 0;
    window_steps_ = 0;
    window_start_ = Clock::now();
  }

  void checkpoint_if_due() {
    if (std::chrono::duration<double>(Clock::now() - last_checkpoint_).count() <
        o_.checkpoint_minutes * 60)
      return;
    save_checkpoint();
    last_checkpoint_ = Clock::now();
  }

  // The final checkpoint and plot, then the weights unless the run was interrupted.
  TrainResult finish() {
    bar_->finish();
    result_.steps = step_;
    if (result_.out_of_time) {
      log_ << "time budget of " << o_.max_minutes << " min reached at step " << step_ << "\n";
    }
    save_checkpoint();
    if (!rows_.empty()) plot_log(dir_ / "loss.png", rows_);
    if (result_.interrupted) {
      log_ << "stopped at step " << step_ << "; checkpoint " << checkpoint_path().string()
           << " (run again with the same output folder to resume)\n";
      return result_;
    }
    const fs::path model_path = dir_ / "model.safetensors";
    net_->to(at::kCPU);
    save_model(model_path.string(), net_, export_info(), o_.export_dtype);
    result_.model_path = model_path.string();
    log_ << "wrote " << result_.model_path << "\n";
    return result_;
  }

 private:
  fs::path checkpoint_path() const { return dir_ / "checkpoint.pt"; }

  // Fine-tuning: the init weights (unless the checkpoint's replace them) and their step count.
  void start_from_init(bool resuming) {
    if (resuming) {
      // The weights come from the checkpoint; the init file only gives its step count. Gone
      // or broken by now, it costs only that count: the run still resumes and exports.
      try {
        init_steps_ =
            model_info(read_safetensors(o_.init_weights), o_.init_weights).total_steps();
      } catch (const Error& e) {
        log_ << "warning: cannot read the init weights' step count (" << e.what()
             << "); the model records only this run's steps\n";
      }
      return;
    }
    const WeightsFile file = read_safetensors(o_.init_weights);
    const ModelInfo init_info = model_info(file, o_.init_weights);
    init_steps_ = init_info.total_steps();
    if (network_config_to_json(init_info.config) == network_config_to_json(o_.network)) {
      load_module_tensors(*net_, file, o_.init_weights);
      log_ << "starting from " << o_.init_weights << " (" << init_steps_ << " steps)\n";
      return;
    }
    if (!can_widen(init_info.config, o_.network)) {
      throw Error(ErrorCode::kInvalidArgument,
                  "init weights " + o_.init_weights + " are for network " +
                      network_config_to_json(init_info.config) + ", not " +
                      network_config_to_json(o_.network) +
                      " (only a larger --width and added --coordinates may differ: the weights are "
                      "then widened)");
    }
    UNet narrow(init_info.config);
    load_module_tensors(*narrow, file, o_.init_weights);
    widen_network(*narrow, *net_, stream_seed(o_.seed, 4));
    log_ << "starting from " << o_.init_weights << " (" << init_steps_ << " steps), widened "
         << describe_network(init_info.config) << " -> " << describe_network(o_.network)
         << " (same function)\n";
  }

  void resume() {
    Checkpoint cp = read_checkpoint(checkpoint_path().string());
    if (cp.network_json != network_config_to_json(o_.network)) {
      throw Error(ErrorCode::kInvalidArgument,
                  "checkpoint " + checkpoint_path().string() + " is for network " +
                      cp.network_json + ", not " + network_config_to_json(o_.network) +
                      " (use another output folder or matching --width/--depth)");
    }
    apply_checkpoint(cp, *net_, adam_, device_);
    set_generator_state(data_gen_, cp.data_rng);
    set_generator_state(loss_gen_, cp.loss_rng);
    set_generator_state(dropout_gen_, cp.dropout_rng);
    result_.start_step = cp.step;
    elapsed_before_ = cp.elapsed_seconds;
    log_ << "resuming " << checkpoint_path().string() << " at step " << cp.step << "\n";
  }

  void save_checkpoint() {
    Checkpoint cp;
    cp.step = step_;
    cp.elapsed_seconds = elapsed();
    cp.network_json = network_config_to_json(o_.network);
    cp.data_rng = generator_state(data_gen_);
    cp.loss_rng = generator_state(loss_gen_);
    cp.dropout_rng = generator_state(dropout_gen_);
    write_checkpoint(checkpoint_path().string(), cp, *net_, adam_);
  }

  // What the weights file records of this run.
  ModelInfo export_info() const {
    ModelInfo info;
    info.config = o_.network;
    info.training_steps = step_;
    info.generator_version = o_.dataset_dir.empty()
                                 ? "flashmat-synth/" + std::to_string(o_.synth.version)
                                 : "dataset:" + o_.dataset_dir;
    const nlohmann::json evaluation = {{"validation_rendering_loss", result_.validation_loss},
                                       {"validation_samples", validation_.size()},
                                       {"validation_seed", kValidationSeed},
                                       {"final_train_loss", result_.last_train_loss}};
    info.evaluation = evaluation.dump();
    info.description = o_.description;
    info.extra["loss"] = train_loss_name(o_.loss);
    info.extra["batch"] = std::to_string(o_.batch);
    info.extra["learning_rate"] = std::to_string(o_.learning_rate);
    if (o_.final_learning_rate >= 0) {
      info.extra["final_learning_rate"] = std::to_string(o_.final_learning_rate);
    }
    if (!o_.init_weights.empty()) {
      info.extra["init_weights"] = o_.init_weights;
      info.steps_before = init_steps_;
    }
    info.extra["seed"] = std::to_string(o_.seed);
    if (o_.training_gloss_share >= 0) {
      info.extra["training_gloss_share"] = std::to_string(o_.training_gloss_share);
    }
    // The extra loss terms, where set, so that a stage's loss is in its own keys and not only
    // in the free-text command line.
    if (o_.normal_weight >= 0) info.extra["normal_weight"] = std::to_string(o_.normal_weight);
    if (o_.diffuse_weight > 0) info.extra["diffuse_weight"] = std::to_string(o_.diffuse_weight);
    if (o_.specular_weight > 0) info.extra["specular_weight"] = std::to_string(o_.specular_weight);
    if (o_.imprint_weight > 0) info.extra["imprint_weight"] = std::to_string(o_.imprint_weight);
    if (o_.grain_weight > 0) info.extra["grain_weight"] = std::to_string(o_.grain_weight);
    return info;
  }

  const TrainOptions& o_;
  std::ostream& log_;
  const at::Device device_;
  const fs::path dir_;
  std::unique_ptr<BatchSource> source_;
  UNet net_;
  torch::optim::Adam adam_;
  at::Generator data_gen_, loss_gen_, dropout_gen_;
  const RenderingLossOptions loss_options_;
  ValidationSet validation_;
  TrainResult result_;
  std::vector<CsvRow> rows_;
  int64_t init_steps_ = 0;  // the init weights' own training, recorded in the export
  double elapsed_before_ = 0;
  int64_t step_ = 0;
  bool interactive_ = false;
  std::optional<ProgressBar> bar_;
  Clock::time_point start_, last_checkpoint_, window_start_;
  double window_loss_ = 0;
  int64_t window_steps_ = 0;
};

// Checks that need no allocation, then the output folder; before anything heavy is built.
void prepare(const TrainOptions& options) {
  options.validate();
  if (options.device != "cpu" && !torch::cuda::is_available()) {
    throw Error(ErrorCode::kUnsupported, "device " + options.device +
                                             " requested but CUDA is "
                                             "not available in this build");
  }
  if (options.threads > 0) at::set_num_threads(options.threads);
  keep_freed_memory();
  const fs::path dir(options.output_dir);
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (!fs::is_directory(dir)) throw Error(ErrorCode::kIoError, "cannot create " + dir.string());
}

}  // namespace

TrainResult train(const TrainOptions& options, std::ostream& log, const std::atomic<bool>* stop) {
  prepare(options);
  TrainingRun run(options, log);
  while (run.step_count() < options.steps) {
    if (stop && stop->load()) {
      run.result().interrupted = true;
      break;
    }
    if (run.budget_spent()) {
      run.result().out_of_time = true;
      break;
    }
    run.step();
    run.log_if_due();
    run.checkpoint_if_due();
  }
  return run.finish();
}

}  // namespace flashmat
