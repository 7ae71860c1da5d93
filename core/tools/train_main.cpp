// flashmat-train: trains the network (train.h) on procedural data or a dataset folder, with
// checkpoints, exact resume, a CSV log, a loss plot and a final safetensors export. Ctrl-C
// writes a checkpoint and exits; running the same command again resumes.
#include <atomic>
#include <csignal>
#include <iostream>
#include <sstream>
#include <string>

#include "cli_args.h"
#include "flashmat/base/error.h"
#include "flashmat/synth/materials.h"
#include "flashmat/train/train.h"

using namespace flashmat;

namespace {

const char* kUsage = R"(usage: flashmat-train [options]
  --out DIR              run folder: checkpoint.pt, log.csv, loss.png, model.safetensors
                         (default runs/train); an existing checkpoint there is resumed
  --dataset DIR          train on a paper-format dataset folder (default: procedural data)
  --classes a,b,...      procedural classes (default all nine)
  --width W              channel multiplier, 1.0 = the paper's 64 base filters (default 1.0)
  --depth D              encoder levels, 2-8 (default 8)
  --resolution S         training crop side (default 256)
  --steps N              total steps (default 400000)
  --max-minutes M        wall-clock budget, counted across resumes: stop at M minutes and
                         export as if done (default: none)
  --batch B              batch size (default 8)
  --lr X                 Adam learning rate (default 2e-5)
  --lr-final X           cosine decay of the rate to X at the last step (default: constant)
  --lr-decay-steps N     length of that decay in steps (default: --steps)
  --init FILE            start from these weights (fine-tuning; ignored when resuming)
  --beta1 X              Adam beta1 (default 0.5)
  --loss paper|mixed|relit   rendering loss; + 0.1 map L1; or mixed + 1.0 normal L1 + linear
                         relighting from the capture camera (default paper)
  --normal-weight X      extra L1 weight on the unit normals (default: the loss's own, 0; relit 1)
  --bf16                 CPU bf16 autocast for the network
  --device cpu|cuda      (default cpu)
  --threads T            intra-op threads (default: torch's choice)
  --seed S               weights, data and loss configurations (default 1)
  --checkpoint-minutes M (default 15)
  --log-every N          steps per log row (default 50)
  --eval-every N         steps between validations (default 1000)
  --eval-samples N       fixed validation set size (default 32)
  --export-dtype F16|BF16|F32   storage of the final weights (default F16)
  --no-resume            start over even if a checkpoint exists
  --help, --version
)";

const cli::Tool kTool{"flashmat-train", kUsage};

std::atomic<bool> g_stop{false};
// First Ctrl-C: checkpoint and stop after the current step. A second one kills at once.
extern "C" void on_signal(int sig) {
  g_stop.store(true);
  std::signal(sig, SIG_DFL);
}

TrainLoss loss_flag(const std::string& name) {
  try {
    return parse_train_loss(name);
  } catch (const Error& e) {
    kTool.fail(e.what());
  }
}

TrainOptions parse(int argc, char** argv) {
  TrainOptions o;
  std::ostringstream command;
  for (int i = 0; i < argc; ++i) command << (i ? " " : "") << argv[i];
  o.description = command.str();
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) kTool.fail(flag + " needs a value");
      return argv[++i];
    };
    if (flag == "--out")
      o.output_dir = value();
    else if (flag == "--dataset")
      o.dataset_dir = value();
    else if (flag == "--width")
      o.network.width = kTool.number(flag, value(), 0.01, 4.0);
    else if (flag == "--depth")
      o.network.depth = kTool.number(flag, value(), 2, 8);
    else if (flag == "--resolution")
      o.resolution = kTool.number<int64_t>(flag, value(), 16, 2048);
    else if (flag == "--steps")
      o.steps = kTool.number<int64_t>(flag, value(), 1, 100'000'000);
    else if (flag == "--max-minutes")
      o.max_minutes = kTool.number(flag, value(), 0.0, 1e6);
    else if (flag == "--batch")
      o.batch = kTool.number<int64_t>(flag, value(), 1, 1024);
    else if (flag == "--lr")
      o.learning_rate = kTool.number(flag, value(), 1e-9, 1.0);
    else if (flag == "--lr-final")
      o.final_learning_rate = kTool.number(flag, value(), 0.0, 1.0);
    else if (flag == "--lr-decay-steps")
      o.decay_steps = kTool.number<int64_t>(flag, value(), 1, 100'000'000);
    else if (flag == "--init")
      o.init_weights = value();
    else if (flag == "--beta1")
      o.beta1 = kTool.number(flag, value(), 0.0, 0.9999);
    else if (flag == "--loss")
      o.loss = loss_flag(value());
    else if (flag == "--normal-weight")
      o.normal_weight = kTool.number(flag, value(), 0.0, 100.0);
    else if (flag == "--bf16")
      o.bf16 = true;
    else if (flag == "--device")
      o.device = value();
    else if (flag == "--threads")
      o.threads = kTool.number(flag, value(), 1, 256);
    else if (flag == "--seed")
      o.seed = kTool.number<uint64_t>(flag, value(), 0, UINT64_MAX);
    else if (flag == "--checkpoint-minutes")
      o.checkpoint_minutes = kTool.number(flag, value(), 0.01, 1e6);
    else if (flag == "--log-every")
      o.log_every = kTool.number<int64_t>(flag, value(), 1, 1'000'000);
    else if (flag == "--eval-every")
      o.eval_every = kTool.number<int64_t>(flag, value(), 1, 100'000'000);
    else if (flag == "--eval-samples")
      o.eval_samples = kTool.number<int64_t>(flag, value(), 0, 10000);
    else if (flag == "--no-resume")
      o.resume = false;
    else if (flag == "--export-dtype") {
      try {
        o.export_dtype = parse_weights_dtype(value());
      } catch (const Error& e) {
        kTool.fail(e.what());
      }
    } else if (flag == "--classes") {
      std::stringstream ss(value());
      for (std::string name; std::getline(ss, name, ',');) {
        if (!name.empty()) o.synth.classes.push_back(name);
      }
    } else if (cli::Tool::is_informational(flag)) {
      kTool.inform(flag);
    } else {
      kTool.fail("unknown argument '" + flag + "'");
    }
  }
  return o;
}

}  // namespace

int main(int argc, char** argv) {
  const TrainOptions options = parse(argc, argv);
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  try {
    const TrainResult r = train(options, std::cerr, &g_stop);
    if (r.interrupted) return 130;
    std::cout << r.model_path << "\n";
    return 0;
  } catch (const Error& e) {
    std::cerr << "flashmat-train: " << e.what() << " [" << error_code_name(e.code()) << "]\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "flashmat-train: " << e.what() << "\n";
    return 1;
  }
}
