// flashmat-synth: writes synthetic training samples in the paper's dataset format (one PNG per
// sample: input | normal | diffuse | roughness | specular), contact sheets of the procedural
// material classes, or the generators' parameter tables.
//
// Sample i depends only on --seed and i (chunks of kChunk samples each get their own seeded
// generator), so the output is the same for any --threads.
#include <torch/torch.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "cli_args.h"
#include "flashmat/base/error.h"
#include "flashmat/base/memory.h"
#include "flashmat/base/progress.h"
#include "flashmat/maps/map_io.h"
#include "flashmat/synth/materials.h"
#include "flashmat/synth/synth.h"

namespace fs = std::filesystem;
using namespace flashmat;

namespace {

constexpr int64_t kChunk = 8;

const char* kUsage = R"(usage:
  flashmat-synth --count N --out DIR [--seed S] [--size 256] [--threads T]
                 [--classes a,b,...] [--jpeg-prob P] [--mix-prob P] [--photos] [--quiet]
                 [--generator-version N]
  flashmat-synth --contact-sheet DIR [--seed S] [--classes a,b,...] [--rows 4] [--tile 128]
                 [--generator-version N]
  flashmat-synth --list-parameters
  flashmat-synth --stats [--seed S] [--classes a,b,...] [--rows 24] [--size 256]
                 [--generator-version N]
  flashmat-synth --help | --version

Writes N synthetic samples (flash photo and SVBRDF maps, 5 tiles side by side) into DIR,
with --photos also each flash photo alone as NNNNNN-class.jpg (sRGB, quality 92, as a phone
stores it; it covers the 50 degree training field of view, so upload it with --fov 50);
or one contact sheet DIR/materials-<class>.png per class (rows: samples; columns: input,
normal, diffuse, roughness, specular; albedos sRGB-encoded for display); or the generators'
parameters as Markdown tables; or 10/50/90th percentiles of normal tilt, roughness, diffuse
and specular per class over --rows samples. --generator-version N (2-13, default 12) draws as
that version of the generator did (synth.h SynthConfig::for_version); contact sheets and
--stats take only its material parameters (not its finishes or camera). Classes: paint
plastic leather metal wood fabric stone tiles ground.
)";

const cli::Tool kTool{"flashmat-synth", kUsage};

struct Args {
  int64_t count = -1;
  std::string out, contact_sheet;
  bool list_parameters = false, stats = false, quiet = false, photos = false;
  uint64_t seed = 0;
  int64_t size = 256, threads = 2, rows = 0, tile = 128;  // rows 0: 4 per sheet, 24 for stats
  std::vector<std::string> classes;
  std::optional<double> jpeg_prob, mix_prob;  // absent: the version's own
  int generator_version = kGeneratorVersion;
  SynthConfig config() const {
    SynthConfig c = SynthConfig::for_version(generator_version);
    c.size = size;
    c.classes = classes;
    if (mix_prob) c.mix_probability = *mix_prob;
    if (jpeg_prob) c.camera.jpeg_probability = *jpeg_prob;
    return c;
  }
};

const args::ArgSpec kSpec{{"--count", "--out", "--seed", "--size", "--threads", "--jpeg-prob",
                            "--mix-prob", "--contact-sheet", "--rows", "--tile", "--classes",
                            "--generator-version"},
                           {"--list-parameters", "--stats", "--quiet", "--photos"},
                           {},
                           false};

Args read(const args::ParsedArgs& p) {
  Args a;
  a.count = p.number<int64_t>("--count", a.count, 1, 100'000'000);
  a.out = p.value("--out");
  a.seed = p.number<uint64_t>("--seed", a.seed, 0, INT64_MAX);
  a.size = p.number<int64_t>("--size", a.size, 16, 4096);
  a.threads = p.number<int64_t>("--threads", a.threads, 1, 256);
  if (p.has("--jpeg-prob")) a.jpeg_prob = p.number("--jpeg-prob", 0.0, 0.0, 1.0);
  a.generator_version = p.number("--generator-version", a.generator_version,
                                 kOldestGeneratorVersion, kNewestGeneratorVersion);
  if (p.has("--mix-prob")) a.mix_prob = p.number("--mix-prob", 0.0, 0.0, 1.0);
  a.contact_sheet = p.value("--contact-sheet");
  a.rows = p.number<int64_t>("--rows", a.rows, 1, 64);
  a.tile = p.number<int64_t>("--tile", a.tile, 16, 1024);
  a.list_parameters = p.flag("--list-parameters");
  a.stats = p.flag("--stats");
  a.quiet = p.flag("--quiet");
  a.photos = p.flag("--photos");
  if (p.has("--classes")) {
    for (const auto& name : cli::comma_list(p.value("--classes"))) {
      try {
        material_class_id(name);
      } catch (const Error& e) {
        throw args::UsageError(std::string("--classes: ") + e.what());
      }
      a.classes.push_back(name);
    }
    if (a.classes.empty()) throw args::UsageError("--classes needs at least one class name");
  }
  return a;
}

Args parse(int argc, char** argv) {
  Args a = kTool.parse(argc, argv, kSpec, read);
  const int modes =
      (a.count > 0 || !a.out.empty()) + !a.contact_sheet.empty() + a.list_parameters + a.stats;
  if (modes != 1) {
    kTool.fail("choose one of --count/--out, --contact-sheet, --list-parameters, --stats");
  }
  if (a.rows == 0) a.rows = a.stats ? 24 : 4;
  if (!a.contact_sheet.empty() || a.list_parameters || a.stats) return a;
  if (a.count <= 0) kTool.fail("--count is required with --out");
  if (a.out.empty()) kTool.fail("--out is required with --count");
  return a;
}

// splitmix64: independent, well-mixed seeds for the chunks of one run.
uint64_t chunk_seed(uint64_t seed, uint64_t chunk) {
  uint64_t z = seed + 0x9e3779b97f4a7c15ull * (chunk + 1);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

void make_dir(const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) {
    throw Error(ErrorCode::kIoError,
                "cannot create directory " + dir.string() + ": " + ec.message());
  }
}

int write_dataset(const Args& a) {
  const Synthesizer synth(a.config());
  make_dir(a.out);
  const auto& names = material_class_names();
  const int64_t chunks = (a.count + kChunk - 1) / kChunk;
  std::atomic<int64_t> next_chunk{0}, done{0};
  std::atomic<bool> failed{false};
  std::exception_ptr failure;  // the first worker error; written once, under failure_mutex
  std::mutex failure_mutex;

  auto worker = [&] {
    at::set_num_threads(1);  // parallelism is across workers: small tensors scale poorly
    torch::NoGradGuard no_grad;
    try {
      for (int64_t c; !failed && (c = next_chunk++) < chunks;) {
        const int64_t first = c * kChunk, n = std::min(kChunk, a.count - first);
        at::Generator gen = make_cpu_generator(chunk_seed(a.seed, uint64_t(c)));
        SynthesisBatch batch = synth.next(n, gen);
        for (int64_t k = 0; k < n; ++k) {
          char name[64];
          const int64_t id = batch.class_ids[k].item<int64_t>();
          std::snprintf(name, sizeof name, "%06lld-%s.png", static_cast<long long>(first + k),
                        names[id].c_str());
          const at::Tensor photo = batch.photo.slice(0, k, k + 1).cpu();
          write_dataset_sample(fs::path(a.out) / name, {photo, batch.maps.slice(k, 1).to(at::kCPU)});
          if (a.photos) write_jpeg(fs::path(a.out) / fs::path(name).replace_extension(".jpg"), photo[0]);
          ++done;
        }
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(failure_mutex);
      if (!failure) failure = std::current_exception();
      failed = true;
    }
  };
  std::vector<std::thread> pool;
  for (int64_t t = 0; t < std::min(a.threads, chunks); ++t) pool.emplace_back(worker);
  std::optional<ProgressBar> bar;
  if (!a.quiet) bar.emplace(a.count, std::cerr, ProgressBar::Options{"synth", "samples"});
  while (done < a.count && !failed) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    if (bar) bar->update(done);
  }
  for (auto& t : pool) t.join();
  if (failure) std::rethrow_exception(failure);
  if (bar) {
    bar->update(done);
    bar->finish();
  }
  return 0;
}

// [3,H,W] display tile at `tile` px (area-averaged when smaller).
at::Tensor display_tile(const at::Tensor& img, int64_t tile) {
  at::Tensor x = img.unsqueeze(0).to(at::kFloat);
  if (x.size(1) == 1) x = x.expand({1, 3, -1, -1});
  if (x.size(2) != tile) x = at::adaptive_avg_pool2d(x, {tile, tile});
  return x.squeeze(0);
}

// [3,H,W] in [0,1] -> PNG at maximum compression with 6 bits per channel (64 levels, scaled
// to 0-252): the sheets live in docs/ and this halves their size at no visible cost.
void write_sheet(const fs::path& path, const at::Tensor& rgb) {
  at::Tensor levels = (rgb.clamp(0, 1) * 63.0).round() * 4.0;
  at::Tensor hwc = levels.to(at::kByte).flip({0}).permute({1, 2, 0});
  hwc = hwc.contiguous();
  const cv::Mat bgr(int(hwc.size(0)), int(hwc.size(1)), CV_8UC3, hwc.data_ptr<uint8_t>());
  if (!cv::imwrite(path.string(), bgr, {cv::IMWRITE_PNG_COMPRESSION, 9})) {
    throw Error(ErrorCode::kIoError, "cannot write " + path.string());
  }
}

int write_contact_sheets(const Args& a) {
  make_dir(a.contact_sheet);
  const std::vector<std::string> classes = a.classes.empty() ? material_class_names() : a.classes;
  at::Generator gen = make_cpu_generator(a.seed);
  const SynthConfig config = a.config();
  for (const auto& name : classes) {
    const auto generator = make_material_generator(name, config.overrides_for(name));
    std::vector<at::Tensor> rows;
    for (int64_t r = 0; r < a.rows; ++r) {
      // One call per sample so per-call choices (noise scales) differ between rows too.
      Svbrdf maps = generator->generate(1, 256, 256, gen);
      // The sheets show materials under one fixed camera, whatever the version: without the
      // beam fall-off, as the sheets in docs/img were drawn (and with the same draws).
      CameraEffects camera;
      camera.flash_falloff_max = 0;
      at::Tensor photo = simulate_flash_photo(maps, camera, gen)[0];
      at::Tensor row = at::cat({display_tile(linear_to_srgb(photo), a.tile),
                                display_tile((maps.normal[0] + 1.0) * 0.5, a.tile),
                                display_tile(linear_to_srgb(maps.diffuse[0]), a.tile),
                                display_tile(maps.roughness[0], a.tile),
                                display_tile(linear_to_srgb(maps.specular[0]), a.tile)},
                               2);
      rows.push_back(row);
    }
    const fs::path path = fs::path(a.contact_sheet) / ("materials-" + name + ".png");
    write_sheet(path, at::cat(rows, 1));
    std::cerr << "wrote " << path.string() << "\n";
  }
  return 0;
}

// Percentiles of what the generators produce, per class: the numbers docs/materials.md quotes.
void print_statistics(const Args& a) {
  at::Generator gen = make_cpu_generator(a.seed);
  const at::Tensor q = at::tensor({0.1, 0.5, 0.9}, at::kFloat);
  auto percentiles = [&](const at::Tensor& x) {
    at::Tensor flat = x.flatten();
    at::Tensor pick = at::randint(0, flat.numel(), {100000}, gen, at::kLong);
    at::Tensor p = at::quantile(flat.index_select(0, pick), q);
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.3f / %.3f / %.3f", p[0].item<float>(), p[1].item<float>(),
                  p[2].item<float>());
    return std::string(buf);
  };
  std::cout << "| class | tilt (degrees) | roughness | diffuse (mean RGB) | specular (mean RGB) |\n"
            << "|---|---|---|---|---|\n";
  const std::vector<std::string> classes = a.classes.empty() ? material_class_names() : a.classes;
  const SynthConfig config = a.config();
  for (const auto& name : classes) {
    const auto generator = make_material_generator(name, config.overrides_for(name));
    std::vector<Svbrdf> parts;
    for (int64_t r = 0; r < a.rows; ++r)
      parts.push_back(generator->generate(1, a.size, a.size, gen));
    const Svbrdf m = cat(parts);
    const at::Tensor tilt = tilt_degrees(m.normal);
    std::cout << "| " << name << " | " << percentiles(tilt) << " | " << percentiles(m.roughness)
              << " | " << percentiles(m.diffuse.mean(1)) << " | " << percentiles(m.specular.mean(1))
              << " |\n";
  }
  if (!a.classes.empty()) return;
  // The training mix as the trainer draws it (class weights, mixing, glossy finishes, photos).
  const int64_t n = std::max<int64_t>(a.rows * 8, 64);
  SynthConfig mix = config;
  mix.classes.clear();
  const Synthesizer synth(mix);
  std::vector<SynthesisBatch> batches;
  for (int64_t done = 0; done < n; done += 8) batches.push_back(synth.next(8, gen));
  std::vector<at::Tensor> photos, ids;
  std::vector<Svbrdf> maps;
  for (auto& b : batches) {
    photos.push_back(b.photo);
    ids.push_back(b.class_ids);
    maps.push_back(b.maps);
  }
  const at::Tensor photo = at::cat(photos), id = at::cat(ids);
  const Svbrdf m = cat(maps);
  const at::Tensor spec = m.specular.mean({1, 2, 3}), rough = m.roughness.mean({1, 2, 3});
  const at::Tensor diffuse = m.diffuse.mean({1, 2, 3});
  const at::Tensor metal = spec > 0.2, glossy = (spec <= 0.2) & (rough < 0.3);
  const at::Tensor clipped = (photo >= 0.999).to(at::kFloat).amax(1).mean({1, 2}) > 0.001;
  auto share = [&](const at::Tensor& t) { return 100.0 * t.to(at::kFloat).mean().item<double>(); };
  const at::Tensor tilt = tilt_degrees(m.normal);
  std::printf(
      "\nTraining mix, %lld samples: tilt %s degrees; metal (mean specular > 0.2) %.0f %%; glossy "
      "dielectric (mean roughness < 0.3) %.0f %%, of them dark (mean diffuse < 0.06) %.0f %%; "
      "photos with a clipped highlight %.0f %%, of glossy dielectrics %.0f %%; photo mean %s\n",
      (long long)n, percentiles(tilt).c_str(), share(metal), share(glossy),
      glossy.sum().item<int64_t>() ? share(diffuse.masked_select(glossy) < 0.06) : 0.0,
      share(clipped), glossy.sum().item<int64_t>() ? share(clipped.masked_select(glossy)) : 0.0,
      percentiles(photo.mean(1)).c_str());
  // How bright the photos that a metal and a dark glossy dielectric could both explain are:
  // where these ranges separate, brightness alone tells the two apart.
  const at::Tensor level = photo.mean({1, 2, 3});
  const at::Tensor dark_glossy = glossy & (diffuse < 0.06);
  auto levels = [&](const at::Tensor& which) {
    return which.sum().item<int64_t>() ? percentiles(level.masked_select(which)) : std::string("-");
  };
  std::printf("photo mean (10th / 50th / 90th percentile): metals %s; dark glossy dielectrics %s\n",
              levels(metal).c_str(), levels(dark_glossy).c_str());
  std::printf("main-material class shares:");
  for (size_t c = 0; c < material_class_names().size(); ++c)
    std::printf(" %s %.0f %%", material_class_names()[c].c_str(), share(id == int64_t(c)));
  std::printf("\n");
}

void list_parameters() {
  for (const auto& name : material_class_names()) {
    const auto g = make_material_generator(name);
    std::cout << "### " << name
              << "\n\n| parameter | range | limits | meaning |\n|---|---|---|---|\n";
    for (const auto& p : g->parameters()) {
      auto range = [](const ParameterRange& r) {
        std::ostringstream s;
        s << r.lo;
        if (r.hi != r.lo) s << " .. " << r.hi;
        return s.str();
      };
      std::cout << "| `" << p.name << "` | " << range(p.range) << " | " << range(p.limits) << " | "
                << p.description << " |\n";
    }
    std::cout << "\n";
  }
}

}  // namespace

int main(int argc, char** argv) {
  reexec_with_huge_pages(argv);  // before any thread: glibc reads it at startup only
  const Args args = parse(argc, argv);
  keep_freed_memory(FreedMemory::kKeepInOneArena);
  try {
    torch::NoGradGuard no_grad;
    at::set_num_threads(int(args.threads));
    if (args.list_parameters) {
      list_parameters();
      return 0;
    }
    if (args.stats) {
      print_statistics(args);
      return 0;
    }
    if (!args.contact_sheet.empty()) return write_contact_sheets(args);
    return write_dataset(args);
  } catch (const Error& e) {
    std::cerr << "flashmat-synth: " << e.what() << " [" << error_code_name(e.code()) << "]\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "flashmat-synth: unexpected error: " << e.what() << "\n";
    return 1;
  }
}
