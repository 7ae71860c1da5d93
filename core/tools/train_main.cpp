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
#include "flashmat/base/memory.h"
#include "flashmat/synth/materials.h"
#include "flashmat/train/train.h"

using namespace flashmat;

namespace {

const char* kUsage = R"(usage: flashmat-train [options]
  --out DIR              run folder: checkpoint.pt, log.csv, loss.png, model.safetensors
                         (default runs/train); an existing checkpoint there is resumed
  --dataset DIR          train on a paper-format dataset folder (default: procedural data)
  --classes a,b,...      procedural classes (default all nine)
  --generator-version N  procedural data as generator version N drew it, 2-13 (default 12;
                         synth.h SynthConfig::for_version), to rerun a stage on its data
  --gloss-share X        share of finishable materials given a glossy finish in the training
                         batches, 0-1 (default: the version's own); validation keeps the version's
  --width W              channel multiplier, 1.0 = the paper's 64 base filters (default 1.0)
  --depth D              encoder levels, 2-8 (default 8)
  --coordinates          give the first layer each pixel's position (network.h); weights
                         without them (--init) gain them with zero weights, same function
  --resolution S         training crop side (default 256)
  --steps N              total steps (default 400000)
  --max-minutes M        wall-clock budget, counted across resumes: stop at M minutes and
                         export as if done (default: none)
  --batch B              batch size (default 8)
  --lr X                 Adam learning rate (default 2e-5)
  --lr-final X           cosine decay of the rate to X at the last step (default: constant)
  --lr-decay-steps N     length of that decay in steps (default: --steps)
  --init FILE            start from these weights (fine-tuning; ignored when resuming);
                         a narrower network's weights are widened to --width
  --beta1 X              Adam beta1 (default 0.5)
  --loss paper|mixed|relit   rendering loss; + 0.1 map L1; or mixed + 1.0 normal L1 + linear
                         relighting from the capture camera (default paper)
  --normal-weight X      extra L1 weight on the unit normals (default: the loss's own, 0; relit 1)
  --diffuse-weight X     extra L1 weight on log(diffuse + 0.01) (default 0)
  --specular-weight X    extra L1 weight on log(specular + 0.01) (default 0)
  --imprint-weight X     extra L1 weight on the large-scale shape of diffuse and roughness,
                         their level taken out (default 0)
  --grain-weight X       extra L1 weight on the diffuse's texture contrast cell by cell
                         (default 0)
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

const args::ArgSpec kSpec{
    {"--out", "--dataset", "--classes", "--generator-version", "--gloss-share", "--width",
     "--depth", "--resolution", "--steps", "--max-minutes", "--batch", "--lr", "--lr-final",
     "--lr-decay-steps", "--init", "--beta1", "--loss", "--normal-weight", "--diffuse-weight",
     "--specular-weight", "--imprint-weight", "--grain-weight", "--device", "--threads", "--seed",
     "--checkpoint-minutes", "--log-every", "--eval-every", "--eval-samples", "--export-dtype"},
    {"--bf16", "--no-resume", "--coordinates"},
    {},
    false};

TrainOptions parse(int argc, char** argv) {
  return kTool.parse(argc, argv, kSpec, [&](const args::ParsedArgs& a) {
    TrainOptions o;
    std::ostringstream command;
    for (int i = 0; i < argc; ++i) command << (i ? " " : "") << argv[i];
    o.description = command.str();
    o.output_dir = a.value("--out", o.output_dir);
    o.dataset_dir = a.value("--dataset", o.dataset_dir);
    if (a.has("--generator-version") && a.has("--dataset"))
      throw args::UsageError("--generator-version applies to procedural data, not to --dataset");
    o.synth = SynthConfig::for_version(a.number("--generator-version", kGeneratorVersion,
                                                kOldestGeneratorVersion, kNewestGeneratorVersion));
    o.synth.classes = cli::comma_list(a.value("--classes"));
    if (a.has("--gloss-share") && a.has("--dataset"))
      throw args::UsageError("--gloss-share applies to procedural data, not to --dataset");
    o.training_gloss_share = a.number("--gloss-share", o.training_gloss_share, 0.0, 1.0);
    o.network.width = a.number("--width", o.network.width, 0.01, 4.0);
    o.network.depth = a.number("--depth", o.network.depth, 2, 8);
    o.network.coordinates = a.flag("--coordinates");
    o.resolution = a.number<int64_t>("--resolution", o.resolution, 16, 2048);
    o.steps = a.number<int64_t>("--steps", o.steps, 1, 100'000'000);
    o.max_minutes = a.number("--max-minutes", o.max_minutes, 0.0, 1e6);
    o.batch = a.number<int64_t>("--batch", o.batch, 1, 1024);
    o.learning_rate = a.number("--lr", o.learning_rate, 1e-9, 1.0);
    o.final_learning_rate = a.number("--lr-final", o.final_learning_rate, 0.0, 1.0);
    o.decay_steps = a.number<int64_t>("--lr-decay-steps", o.decay_steps, 1, 100'000'000);
    o.init_weights = a.value("--init", o.init_weights);
    o.beta1 = a.number("--beta1", o.beta1, 0.0, 0.9999);
    if (a.has("--loss")) o.loss = parse_train_loss(a.value("--loss"));
    o.normal_weight = a.number("--normal-weight", o.normal_weight, 0.0, TrainOptions::kMaxTermWeight);
    o.diffuse_weight = a.number("--diffuse-weight", o.diffuse_weight, 0.0, TrainOptions::kMaxTermWeight);
    o.specular_weight = a.number("--specular-weight", o.specular_weight, 0.0, TrainOptions::kMaxTermWeight);
    o.imprint_weight =
        a.number("--imprint-weight", o.imprint_weight, 0.0, TrainOptions::kMaxTermWeight);
    o.grain_weight = a.number("--grain-weight", o.grain_weight, 0.0, TrainOptions::kMaxTermWeight);
    o.bf16 = a.flag("--bf16");
    o.device = a.value("--device", o.device);
    o.threads = a.number("--threads", o.threads, 1, 256);
    o.seed = a.number<uint64_t>("--seed", o.seed, 0, UINT64_MAX);
    o.checkpoint_minutes = a.number("--checkpoint-minutes", o.checkpoint_minutes, 0.01, 1e6);
    o.log_every = a.number<int64_t>("--log-every", o.log_every, 1, 1'000'000);
    o.eval_every = a.number<int64_t>("--eval-every", o.eval_every, 1, 100'000'000);
    o.eval_samples = a.number<int64_t>("--eval-samples", o.eval_samples, 0, 10000);
    o.resume = !a.flag("--no-resume");
    if (a.has("--export-dtype")) o.export_dtype = parse_weights_dtype(a.value("--export-dtype"));
    return o;
  });
}

}  // namespace

int main(int argc, char** argv) {
  reexec_with_huge_pages(argv);  // before any thread: glibc reads it at startup only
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
