// flashmat-eval: the paper's Table 1 metrics (eval.h) for a trained model and the built-in
// baselines, on the fixed procedural test set or a dataset folder. Writes metrics.json,
// metrics.md, contact_sheet.png and (procedural sets) by_class.md into --out and prints the
// table.
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <sstream>
#include <string>

#include <torch/torch.h>

#include "cli_args.h"
#include "flashmat/base/capture_geometry.h"
#include "flashmat/base/error.h"
#include "flashmat/base/memory.h"
#include "flashmat/model/weights.h"
#include "flashmat/refine/refine_types.h"
#include "flashmat/synth/materials.h"
#include "flashmat/train/eval.h"
#include "flashmat/train/normal_oracle.h"
#include "flashmat/train/photo_finetune.h"
#include "flashmat/train/train.h"

using namespace flashmat;

namespace {

const char* kUsage = R"(usage: flashmat-eval [options]
  --model PATH        weights to evaluate (default: the shipped model)
  --no-model          evaluate the baselines only
  --dataset DIR       paper-format dataset folder (default: procedural test set)
  --suite NAME        procedural suite: test (the training distribution), glossy (glossy
                      dielectrics; also writes gloss.md), relief (strong relief) (default test)
  --samples N         procedural samples, or dataset files (0 = all) (default 200)
  --seed S            procedural seed (default: the suite's own reserved seed)
  --classes C,..      keep only the drawn samples of these classes (e.g. leather): a closer
                      look at one class of a suite; the reports count the samples kept
  --generator-version N   procedural data as generator version N drew it, 2-13 (default 12;
                      synth.h SynthConfig::for_version), to compare on an older version's sets
                      (version 6 was the default of sessions 19-28)
  --resolution S      (default 256); above 256 (a multiple of it) the network runs at 256 and
                      its maps are upsampled guided by the photo, as captures do; the table
                      adds bicubic upsampling and the network run at S itself
  --mean-samples N    generated samples for the mean-maps baseline (default 64)
  --batch B           (default 8)
  --threads T         intra-op threads (default 2)
  --bf16              CPU bf16 autocast for the network
  --symmetries K      average the network over K turns/mirrors of each photo: 1, 2, 4, 8
                      (default 2)
  --attribution       also attribution.md: the network's errors with each of its maps replaced
                      by the truth in turn (eval.h error_attribution); above 256 px also what
                      the truth's detail above 256 px is worth
  --normal-oracle N   also oracle.md: how far N Adam steps of a height fitted to each ideal
                      flash photo, the other maps true, get from a flat normal, alone and with
                      a second photo under an oblique light (normal_oracle.h): what one flash
                      photo can show of the relief at all (the network is not needed)
  --refine            also the network refined against each photo (refine.h; experimental)
  --refine-metal-read X  with --refine: question a hole in the diffuse only when the mean
                      specular luminance is at least X (default 0.1; 0 questions every hole)
  --slope-gains G,..  also the network with its normals' slopes times each gain G (at most 10)
                      (eval.h slope_gain_method): how far its normals are from their best height
  --finetune N        also the network fine-tuned for N steps on each photo (photo_finetune.h;
                      experimental), with --finetune-lr X (default 2e-5) and
                      --finetune-prior W (the maps' pull to the network's, default 1)
  --rows R            contact sheet rows (default 4)
  --sheet-model-only  contact sheet without the baselines (input, ground truth, model)
  --out DIR           output folder (default eval)
  --photos DIR        real photos (.jpg/.png, no ground truth): only a contact sheet of the
                      model and the naive baseline, DIR's photos prepared as the service does
  --fov DEG           with --photos: the camera's field of view (default: EXIF, else a phone's)
  --linear            with --photos: the photos are linear already (no sRGB decode)
  --help, --version
)";

const cli::Tool kTool{"flashmat-eval", kUsage};

struct Args {
  std::string model = FLASHMAT_DEFAULT_MODEL, dataset, out = "eval", photos;
  std::vector<std::string> classes;  // empty: every drawn sample
  bool no_model = false, bf16 = false, linear = false, sheet_model_only = false, refine = false,
       attribution = false;
  double fov = 0, finetune_lr = 2e-5, finetune_prior = 1.0;
  RefineOptions refine_options;
  int finetune_steps = 0, normal_oracle_steps = 0;
  std::vector<double> slope_gains;
  int64_t samples = 200, resolution = 256, mean_samples = 64, batch = 8, rows = 4;
  int threads = 2, symmetries = kDefaultSymmetries, generator_version = kGeneratorVersion;
  uint64_t seed = 0;  // 0: the suite's own
  EvalSuite suite = EvalSuite::kTest;
};

const args::ArgSpec kSpec{
    {"--model",
     "--dataset",
     "--samples",
     "--suite",
     "--seed",
     "--classes",
     "--resolution",
     "--mean-samples",
     "--batch",
     "--threads",
     "--symmetries",
     "--rows",
     "--out",
     "--photos",
     "--fov",
     "--finetune",
     "--finetune-lr",
     "--finetune-prior",
     "--slope-gains",
     "--generator-version",
     "--refine-metal-read",
     "--normal-oracle"},
    {"--no-model", "--bf16", "--attribution", "--refine", "--sheet-model-only", "--linear"},
    {},
    false};

Args parse(int argc, char** argv) {
  return kTool.parse(argc, argv, kSpec, [](const args::ParsedArgs& p) {
    Args a;
    a.model = p.value("--model", a.model);
    a.no_model = p.flag("--no-model");
    a.dataset = p.value("--dataset");
    a.samples = p.number<int64_t>("--samples", a.samples, 0, 1'000'000);
    if (p.has("--suite")) a.suite = parse_eval_suite(p.value("--suite"));
    a.seed = p.number<uint64_t>("--seed", a.seed, 0, UINT64_MAX);
    a.classes = cli::comma_list(p.value("--classes"));
    for (const auto& c : a.classes)
      material_class_id(c);  // refuses an unknown name, listing the known
    a.resolution = p.number<int64_t>("--resolution", a.resolution, 16, 2048);
    a.mean_samples = p.number<int64_t>("--mean-samples", a.mean_samples, 1, 100000);
    a.batch = p.number<int64_t>("--batch", a.batch, 1, 1024);
    a.threads = p.number("--threads", a.threads, 1, 256);
    a.bf16 = p.flag("--bf16");
    a.symmetries = p.number("--symmetries", a.symmetries, 1, 8);
    a.attribution = p.flag("--attribution");
    a.refine = p.flag("--refine");
    a.refine_options.metal_read_specular =
        p.number("--refine-metal-read", a.refine_options.metal_read_specular, 0.0, 1.0);
    if (p.has("--refine-metal-read") && !a.refine)
      throw args::UsageError("--refine-metal-read needs --refine");
    a.rows = p.number<int64_t>("--rows", a.rows, 1, 64);
    a.out = p.value("--out", a.out);
    a.sheet_model_only = p.flag("--sheet-model-only");
    a.photos = p.value("--photos");
    a.fov = p.number("--fov", a.fov, kMinFovDegrees, kMaxFovDegrees);
    a.linear = p.flag("--linear");
    for (const auto& g : cli::comma_list(p.value("--slope-gains")))
      a.slope_gains.push_back(
          args::parse_number("--slope-gains", g, kMinSlopeGain, kMaxSlopeGain));
    a.generator_version = p.number("--generator-version", a.generator_version,
                                   kOldestGeneratorVersion, kNewestGeneratorVersion);
    a.finetune_steps = p.number("--finetune", a.finetune_steps, 0, 1000);
    a.normal_oracle_steps = p.number("--normal-oracle", a.normal_oracle_steps, 0, 5000);
    if (a.normal_oracle_steps > 0 && !a.photos.empty())
      throw args::UsageError("--normal-oracle needs a set with ground truth");
    a.finetune_lr = p.number("--finetune-lr", a.finetune_lr, 1e-9, 1.0);
    a.finetune_prior = p.number("--finetune-prior", a.finetune_prior, 0.0, 1e6);
    if (!a.slope_gains.empty() && (a.no_model || !a.photos.empty()))
      throw args::UsageError("--slope-gains needs the model and a set with ground truth");
    if (a.dataset.empty() && a.samples == 0)
      throw args::UsageError("--samples must be >= 1 for procedural data");
    return a;
  });
}

// The network fine-tuned on each photo (photo_finetune.h), as --finetune asks.
MapPredictor finetuned_method(UNet net, const Args& a) {
  FinetuneOptions fo;
  fo.steps = a.finetune_steps;
  fo.learning_rate = a.finetune_lr;
  fo.prior_weight = a.finetune_prior;
  fo.bf16 = a.bf16;
  fo.symmetries = a.symmetries;
  // The one network, tuned and restored photo by photo (evaluate() calls it in turn).
  return [net, fo](const at::Tensor& photos) mutable { return finetune_on_photos(net, photos, fo); };
}

// --photos: the model and the naive baseline on real photos, as a contact sheet.
int photo_sheet(const Args& a) {
  PhotoOptions options;
  options.output_size = int(a.resolution);
  options.input_is_linear = a.linear;
  if (a.fov > 0) options.fov_degrees = a.fov;
  const EvalSet set = photo_folder_set(a.photos, options);
  std::vector<std::pair<std::string, MapPredictor>> methods;
  if (!a.no_model) {
    const UNet net = load_model(a.model);
    methods.emplace_back("network",
                         upsampled_method(network_method(net, a.bf16, a.symmetries), true));
    if (a.refine)
      methods.emplace_back(
          "refined", refined_method(network_method(net, a.bf16, a.symmetries), a.refine_options));
    if (a.finetune_steps > 0) methods.emplace_back("fine-tuned", finetuned_method(net, a));
  }
  methods.emplace_back("naive", naive_baseline());
  std::filesystem::create_directories(a.out);
  const std::string path = (std::filesystem::path(a.out) / "photos_sheet.png").string();
  write_contact_sheet(path, set, methods, int(std::min<int64_t>(set.size(), 64)));
  std::cout << "wrote " << path << " for " << set.source << "\n";
  return 0;
}

// The methods compared: the model as captures run it (and the variants asked for), then
// the baselines.
std::vector<std::pair<std::string, MapPredictor>> methods_for(const Args& a,
                                                              const SynthConfig& synth) {
  std::vector<std::pair<std::string, MapPredictor>> methods;
  if (!a.no_model) {
    ModelInfo info;
    UNet net = load_model(a.model, &info);
    std::cerr << "model " << a.model << " (" << info.total_steps() << " steps)\n";
    if (a.resolution > kNetworkResolution) {
      // What captures do above the network's side, against bicubic upsampling and against
      // the network run at the photo's side.
      const MapPredictor at_network_side = network_method(net, a.bf16, a.symmetries);
      methods.emplace_back("network", upsampled_method(at_network_side, true));
      methods.emplace_back("bicubic", upsampled_method(at_network_side, false));
      methods.emplace_back("network at full side", at_network_side);
    } else {
      methods.emplace_back("network", network_method(net, a.bf16, a.symmetries));
    }
    if (a.refine) {
      methods.emplace_back(
          "refined", refined_method(network_method(net, a.bf16, a.symmetries), a.refine_options));
    }
    if (a.finetune_steps > 0) methods.emplace_back("fine-tuned", finetuned_method(net, a));
    for (double gain : a.slope_gains) {
      std::ostringstream name;
      name << "network, slopes x" << gain;
      methods.emplace_back(name.str(), slope_gain_method(methods[0].second, gain));
    }
  }
  methods.emplace_back("naive", naive_baseline());
  // The training distribution's mean, from its own fixed seed (not the test seed).
  methods.emplace_back("mean maps", constant_maps_baseline(training_mean_maps(
                                        synth, a.mean_samples, kValidationSeed + 7)));
  return methods;
}

void write_text(const std::filesystem::path& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
  if (!out) throw Error(ErrorCode::kIoError, "cannot write " + path.string());
}

}  // namespace

int main(int argc, char** argv) {
  reexec_with_huge_pages(argv);  // before any thread: glibc reads it at startup only
  const Args a = parse(argc, argv);
  try {
    at::set_num_threads(a.threads);
    keep_freed_memory();
    if (!a.photos.empty()) return photo_sheet(a);
    SynthConfig synth = SynthConfig::for_version(a.generator_version);
    synth.size = a.resolution;
    EvalSet set = a.dataset.empty() ? suite_eval_set(a.suite, synth, a.samples, a.seed)
                                    : dataset_eval_set(a.dataset, a.resolution, a.samples);
    if (!a.classes.empty()) set = only_groups(set, a.classes);
    const auto methods = methods_for(a, synth);
    NamedMetrics results;
    std::vector<std::pair<std::string, NamedMetrics>> by_class;
    for (const auto& [name, method] : methods) {
      std::cerr << "evaluating " << name << " on " << set.size() << " samples\n";
      std::vector<EvalMetrics> per_sample;
      results.emplace_back(name, evaluate(method, set, a.batch, &per_sample));
      if (!set.groups.empty())
        by_class.emplace_back(name, average_by_group(per_sample, set.groups));
    }
    std::filesystem::create_directories(a.out);
    const std::filesystem::path out(a.out);
    write_text(out / "metrics.json", metrics_json(results, set.source) + "\n");
    const std::string table = metrics_markdown(results);
    const std::string heading =
        "RMSE on " + set.source + ", " + std::to_string(set.size()) + " samples";
    write_text(out / "metrics.md", heading + "\n\n" + table);
    // Where the errors are: by the main material's class (procedural sets only).
    if (by_class.size() >= 2) {
      write_text(out / "by_class.md",
                 heading + ", by the main material's class\n\n" + group_markdown(by_class));
    }
    // Glossy dielectrics: is the specular a dielectric's, is there a hole under the highlight?
    if (a.dataset.empty() && a.suite == EvalSuite::kGlossy) {
      std::string report = heading + ": dielectric checks (eval.h GlossCheck)\n\n";
      const std::vector<std::string> darkness = darkness_groups(set.maps);
      for (const auto& [name, method] : methods) {
        if (name == "mean maps") continue;
        const std::vector<GlossCheck> checks = gloss_checks(method, set, a.batch);
        report += "### " + name + "\n\n" + gloss_markdown(checks, set.groups) +
                  "\nBy the true diffuse's mean luminance:\n\n" + gloss_markdown(checks, darkness) +
                  "\n";
      }
      write_text(out / "gloss.md", report);
      std::cout << report;
    }
    if (a.attribution && !a.no_model) {
      std::cerr << "attributing the network's errors\n";
      write_text(out / "attribution.md",
                 heading + ": the network with one map at a time replaced by the truth\n\n" +
                     metrics_markdown(error_attribution(methods[0].second, set, a.batch)));
    }
    if (a.normal_oracle_steps > 0) {
      std::cerr << "fitting the normal oracle (" << a.normal_oracle_steps << " steps a batch)\n";
      NormalOracleOptions oo;
      oo.steps = a.normal_oracle_steps;
      oo.batch = a.batch;
      oo.second_light =
          std::array<double, 3>{1.2, 0.6, 1.6};  // oblique, and none of the evaluation's lights
      const NormalObservability report = normal_observability(set, oo);
      const NamedMetrics& rows = report.rows;
      // The flash view's own error, from the two averages (rendering is over all evaluation
      // lights, novel lights over all but the flash): how closely each explains the photo.
      std::ostringstream fit;
      fit << std::fixed << std::setprecision(4)
          << "| method | flash view (the photo) | normal / flat |\n|---|---|---|\n";
      const double n_lights = double(kEvaluationLights.size());
      for (const auto& [name, m] : rows)
        fit << "| " << name << " | " << m.rendering * n_lights - m.relit * (n_lights - 1) << " | "
            << m.normal / rows.front().second.normal << " |\n";
      write_text(out / "oracle.md",
                 heading + ": normals fitted to ideal photos, every other map true\n\n" +
                     metrics_markdown(rows) + "\n" + fit.str());
      // What the oracle's normals look like beside the truth (and the network's, if any).
      std::vector<std::pair<std::string, MapPredictor>> sheet;
      if (!a.no_model) sheet.push_back(methods[0]);
      for (size_t i = 1; i < rows.size(); ++i)
        sheet.emplace_back(rows[i].first, replay_method(report.maps[i]));
      write_contact_sheet((out / "oracle_sheet.png").string(), set, sheet, int(a.rows));
    }
    auto sheet_methods = methods;
    if (a.sheet_model_only && !a.no_model) sheet_methods.resize(1);  // methods[0] is the model
    write_contact_sheet((out / "contact_sheet.png").string(), set, sheet_methods, int(a.rows));
    std::cout << table;
    return 0;
  } catch (const Error& e) {
    std::cerr << "flashmat-eval: " << e.what() << " [" << error_code_name(e.code()) << "]\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "flashmat-eval: " << e.what() << "\n";
    return 1;
  }
}
