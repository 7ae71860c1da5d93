// The training loop, checkpoints and logs; see train.h.
#include "flashmat/train.h"

#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include <ATen/CPUGeneratorImpl.h>
#include <nlohmann/json.hpp>

#include "flashmat/error.h"
#include "flashmat/progress.h"
#include "flashmat/weights.h"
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
  const fs::path tmp = path.string() + ".tmp";
  {
    std::ofstream out(tmp);
    out << "step,train_loss,val_loss,samples_per_second,elapsed_seconds\n";
    char buf[160];
    for (const auto& r : rows) {
      std::string train = r.train >= 0 ? std::to_string(r.train) : "";
      std::string val = r.val >= 0 ? std::to_string(r.val) : "";
      std::snprintf(buf, sizeof buf, "%lld,%s,%s,%.3f,%.1f\n", static_cast<long long>(r.step),
                    train.c_str(), val.c_str(), r.rate, r.elapsed);
      out << buf;
    }
    if (!out) throw Error(ErrorCode::kIoError, "cannot write " + tmp.string());
  }
  fs::rename(tmp, path);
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
  require(loss == "paper" || loss == "mixed" || loss == "relit",
          "loss must be \"paper\", \"mixed\" or \"relit\"");
  require(normal_weight <= 100, "normal weight must be at most 100 (negative: the loss's own)");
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
}

TrainResult train(const TrainOptions& options, std::ostream& log, const std::atomic<bool>* stop) {
  options.validate();
  if (options.device != "cpu" && !torch::cuda::is_available()) {
    throw Error(ErrorCode::kUnsupported, "device " + options.device +
                                             " requested but CUDA is "
                                             "not available in this build");
  }
  if (options.threads > 0) at::set_num_threads(options.threads);
  keep_freed_memory();
  const at::Device device(options.device);
  const fs::path dir(options.output_dir);
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (!fs::is_directory(dir)) throw Error(ErrorCode::kIoError, "cannot create " + dir.string());
  const fs::path checkpoint_path = dir / "checkpoint.pt", log_path = dir / "log.csv",
                 plot_path = dir / "loss.png", model_path = dir / "model.safetensors";

  SynthConfig synth = options.synth;
  synth.size = options.resolution;
  synth.device = "cpu";  // drawn on the CPU from CPU generators; moved to the device below
  std::unique_ptr<BatchSource> source =
      options.dataset_dir.empty() ? make_procedural_source(synth, options.resolution)
                                  : make_dataset_source(options.dataset_dir, options.resolution);

  UNet net(options.network);
  net->initialize(stream_seed(options.seed, 0));
  net->to(device);
  torch::optim::Adam adam(
      net->parameters(),
      torch::optim::AdamOptions(options.learning_rate).betas({options.beta1, 0.999}).eps(1e-8));
  at::Generator data_gen = make_cpu_generator(stream_seed(options.seed, 1));
  at::Generator loss_gen = make_cpu_generator(stream_seed(options.seed, 2));
  at::Generator dropout_gen = at::detail::getDefaultCPUGenerator();  // at::dropout's source
  set_generator_state(dropout_gen, make_cpu_generator(stream_seed(options.seed, 3)).get_state());

  TrainResult result;
  double elapsed_before = 0;
  const bool resuming = options.resume && fs::exists(checkpoint_path);
  int64_t init_steps = 0;  // the init weights' own training, recorded in the export
  if (!options.init_weights.empty() && !resuming) {
    const WeightsFile file = read_safetensors(options.init_weights);
    const ModelInfo init_info = model_info(file, options.init_weights);
    if (network_config_to_json(init_info.config) != network_config_to_json(options.network)) {
      throw Error(ErrorCode::kInvalidArgument,
                  "init weights " + options.init_weights + " are for network " +
                      network_config_to_json(init_info.config) + ", not " +
                      network_config_to_json(options.network));
    }
    load_module_tensors(*net, file, options.init_weights);
    init_steps = init_info.total_steps();
    log << "starting from " << options.init_weights << " (" << init_steps << " steps)\n";
  }
  if (!options.init_weights.empty() && resuming) {
    // The weights come from the checkpoint; the init file only gives its step count. Gone or
    // broken by now, it costs only that count: the run still resumes and exports.
    try {
      init_steps =
          model_info(read_safetensors(options.init_weights), options.init_weights).total_steps();
    } catch (const Error& e) {
      log << "warning: cannot read the init weights' step count (" << e.what()
          << "); the model records only this run's steps\n";
    }
  }
  if (resuming) {
    Checkpoint cp = read_checkpoint(checkpoint_path.string());
    if (cp.network_json != network_config_to_json(options.network)) {
      throw Error(ErrorCode::kInvalidArgument,
                  "checkpoint " + checkpoint_path.string() + " is for network " + cp.network_json +
                      ", not " + network_config_to_json(options.network) +
                      " (use another output folder or matching --width/--depth)");
    }
    apply_checkpoint(cp, *net, adam, device);
    set_generator_state(data_gen, cp.data_rng);
    set_generator_state(loss_gen, cp.loss_rng);
    set_generator_state(dropout_gen, cp.dropout_rng);
    result.start_step = cp.step;
    elapsed_before = cp.elapsed_seconds;
    log << "resuming " << checkpoint_path.string() << " at step " << cp.step << "\n";
  }
  std::vector<CsvRow> rows = read_log(log_path, result.start_step);
  // A resumed run reports what its log already holds until it logs anew: one resumed only to
  // export (a spent --max-minutes) would otherwise record no validation in the weights.
  for (const auto& r : rows) {
    if (r.train >= 0) result.last_train_loss = r.train;
    if (r.val >= 0) result.validation_loss = r.val;
  }

  const ValidationSet validation =
      make_validation_set(synth, options.eval_samples, kValidationSeed);
  RenderingLossOptions loss_options;
  if (options.loss != "paper") loss_options.map_weight = 0.1;
  if (options.loss == "relit") {
    loss_options.normal_weight = 1.0;
    loss_options.capture_view_configs = 3;
    loss_options.capture_view_weight = 1.0;
  }
  if (options.normal_weight >= 0) loss_options.normal_weight = options.normal_weight;
  auto learning_rate_at = [&](int64_t step) {
    if (options.final_learning_rate < 0) return options.learning_rate;
    const int64_t length = options.decay_steps > 0 ? options.decay_steps : options.steps;
    const double t = std::min(1.0, double(step) / double(length));
    return options.final_learning_rate +
           (options.learning_rate - options.final_learning_rate) * 0.5 * (1 + std::cos(M_PI * t));
  };

  auto save = [&](int64_t step, double elapsed) {
    Checkpoint cp;
    cp.step = step;
    cp.elapsed_seconds = elapsed;
    cp.network_json = network_config_to_json(options.network);
    cp.data_rng = generator_state(data_gen);
    cp.loss_rng = generator_state(loss_gen);
    cp.dropout_rng = generator_state(dropout_gen);
    write_checkpoint(checkpoint_path.string(), cp, *net, adam);
  };

  log << "training " << describe_network(options.network) << " on " << source->describe()
      << ", batch " << options.batch << ", " << options.steps << " steps, " << options.device
      << (options.bf16 ? " bf16" : "") << "\n";
  const bool interactive = &log == &std::cerr && isatty(STDERR_FILENO);
  ProgressBar::Options bar_options;
  bar_options.label = "train";
  bar_options.unit = "samples";
  bar_options.interactive = interactive ? 1 : 0;
  ProgressBar bar((options.steps - result.start_step) * options.batch, log, bar_options);
  const auto start = Clock::now();
  auto last_checkpoint = start;
  auto window_start = start;
  double window_loss = 0;
  int64_t window_steps = 0;
  auto elapsed = [&] {
    return elapsed_before + std::chrono::duration<double>(Clock::now() - start).count();
  };
  auto budget_spent = [&] {
    return options.max_minutes > 0 && elapsed() >= options.max_minutes * 60;
  };

  int64_t step = result.start_step;
  while (step < options.steps) {
    if (stop && stop->load()) {
      result.interrupted = true;
      break;
    }
    if (budget_spent()) {
      result.out_of_time = true;
      break;
    }
    SynthesisBatch batch = source->next(options.batch, data_gen);
    const at::Tensor photo = batch.photo.to(device);
    const Svbrdf target = batch.maps.to(at::TensorOptions(device).dtype(at::kFloat));
    net->train();
    at::Tensor encoded;
    {
      ScopedCpuAutocast autocast(options.bf16 && device.is_cpu());
      encoded = net->forward_linear(photo);
    }
    at::Tensor loss = training_loss(decode_network(encoded), target, loss_options, loss_gen);
    for (auto& group : adam.param_groups()) {
      static_cast<torch::optim::AdamOptions&>(group.options()).lr(learning_rate_at(step));
    }
    adam.zero_grad();
    loss.backward();
    adam.step();
    ++step;
    window_loss += loss.item<double>();
    ++window_steps;
    bar.add(options.batch);

    const bool last = step == options.steps || budget_spent();
    const bool do_eval = validation.size() > 0 && (step % options.eval_every == 0 || last);
    if (step % options.log_every == 0 || do_eval || last) {
      CsvRow row{step, window_loss / window_steps, -1, 0, elapsed()};
      const double window_s = std::chrono::duration<double>(Clock::now() - window_start).count();
      row.rate = window_s > 0 ? window_steps * options.batch / window_s : 0;
      if (do_eval) {
        row.val = validation_loss(*net, validation, options.bf16 && device.is_cpu(), device);
        result.validation_loss = row.val;
      }
      result.last_train_loss = row.train;
      rows.push_back(row);
      write_log(log_path, rows);
      if (do_eval) plot_log(plot_path, rows);
      char buf[200];
      std::snprintf(buf, sizeof buf, "step %lld loss %.4f%s %.2f samples/s",
                    static_cast<long long>(step), row.train,
                    row.val >= 0 ? (" val " + std::to_string(row.val)).c_str() : "", row.rate);
      if (interactive) log << "\r\x1b[K";  // over the progress bar's line
      log << buf << "\n";
      window_loss = 0;
      window_steps = 0;
      window_start = Clock::now();
    }
    if (std::chrono::duration<double>(Clock::now() - last_checkpoint).count() >=
        options.checkpoint_minutes * 60) {
      save(step, elapsed());
      last_checkpoint = Clock::now();
    }
  }
  bar.finish();
  result.steps = step;
  if (result.out_of_time) {
    log << "time budget of " << options.max_minutes << " min reached at step " << step << "\n";
  }
  save(step, elapsed());
  if (!rows.empty()) plot_log(plot_path, rows);
  if (result.interrupted) {
    log << "stopped at step " << step << "; checkpoint " << checkpoint_path.string()
        << " (run again with the same output folder to resume)\n";
    return result;
  }
  ModelInfo info;
  info.config = options.network;
  info.training_steps = step;
  info.generator_version =
      options.dataset_dir.empty() ? options.generator_version : "dataset:" + options.dataset_dir;
  nlohmann::json evaluation = {{"validation_rendering_loss", result.validation_loss},
                               {"validation_samples", validation.size()},
                               {"validation_seed", kValidationSeed},
                               {"final_train_loss", result.last_train_loss}};
  info.evaluation = evaluation.dump();
  info.description = options.description;
  info.extra["loss"] = options.loss;
  info.extra["batch"] = std::to_string(options.batch);
  info.extra["learning_rate"] = std::to_string(options.learning_rate);
  if (options.final_learning_rate >= 0) {
    info.extra["final_learning_rate"] = std::to_string(options.final_learning_rate);
  }
  if (!options.init_weights.empty()) {
    info.extra["init_weights"] = options.init_weights;
    info.steps_before = init_steps;
  }
  info.extra["seed"] = std::to_string(options.seed);
  net->to(at::kCPU);
  save_model(model_path.string(), net, info, options.export_dtype);
  result.model_path = model_path.string();
  log << "wrote " << result.model_path << "\n";
  return result;
}

}  // namespace flashmat
