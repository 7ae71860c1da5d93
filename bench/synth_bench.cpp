// Synthetic training data throughput at 256x256: whole batches (materials, mixing, flash
// photo with camera effects), with intra-op threads or with one worker per thread, plus each
// class generator and the photo simulation alone. Counters: "samples" per second of wall time,
// "cpu_ms" CPU milliseconds (all threads of the process) per sample, which stays meaningful
// when other jobs share the cores (the paper's anchor: ~11.5 CPU-seconds per sample).
//
//   bench_synth --benchmark_counters_tabular=true
#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include <ctime>
#include <thread>
#include <vector>

#include "flashmat/base/memory.h"
#include "flashmat/synth/materials.h"
#include "flashmat/synth/synth.h"

namespace {

using namespace flashmat;

constexpr int64_t kSize = 256;
constexpr int64_t kBatch = 8;

// Process CPU time (every thread) per sample, in milliseconds.
benchmark::Counter cpu_ms_per_sample(std::clock_t start, int64_t samples) {
  const double seconds = double(std::clock() - start) / CLOCKS_PER_SEC;
  return benchmark::Counter(1000.0 * seconds / double(samples));
}

SynthConfig config() {
  SynthConfig c;
  c.size = kSize;
  return c;
}

// One stream of batches; torch parallelises inside each operation over `threads` threads.
void BM_Synthesize(benchmark::State& state) {
  at::set_num_threads(int(state.range(0)));
  torch::NoGradGuard no_grad;
  const Synthesizer synth(config());
  at::Generator gen = make_cpu_generator(1);
  const std::clock_t start = std::clock();
  for (auto _ : state) benchmark::DoNotOptimize(synth.next(kBatch, gen).photo.data_ptr());
  state.counters["samples"] =
      benchmark::Counter(double(state.iterations() * kBatch), benchmark::Counter::kIsRate);
  state.counters["cpu_ms"] = cpu_ms_per_sample(start, state.iterations() * kBatch);
}
BENCHMARK(BM_Synthesize)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// One single-threaded stream per worker thread (what flashmat-synth --threads does).
void BM_SynthesizeWorkers(benchmark::State& state) {
  const int workers = int(state.range(0));
  const Synthesizer synth(config());
  const std::clock_t start = std::clock();
  uint64_t seed = 100;
  for (auto _ : state) {
    std::vector<std::thread> pool;
    for (int w = 0; w < workers; ++w) {
      pool.emplace_back([&synth, s = seed++] {
        at::set_num_threads(1);
        torch::NoGradGuard no_grad;
        at::Generator gen = make_cpu_generator(s);
        benchmark::DoNotOptimize(synth.next(kBatch, gen).photo.data_ptr());
      });
    }
    for (auto& t : pool) t.join();
  }
  const int64_t samples = int64_t(state.iterations()) * kBatch * workers;
  state.counters["samples"] = benchmark::Counter(double(samples), benchmark::Counter::kIsRate);
  state.counters["cpu_ms"] = cpu_ms_per_sample(start, samples);
}
BENCHMARK(BM_SynthesizeWorkers)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// Each class generator alone, single-threaded.
void BM_Generate(benchmark::State& state) {
  at::set_num_threads(1);
  torch::NoGradGuard no_grad;
  const std::string name = material_class_names()[state.range(0)];
  state.SetLabel(name);
  const auto generator = make_material_generator(name);
  at::Generator gen = make_cpu_generator(2);
  const std::clock_t start = std::clock();
  for (auto _ : state) {
    benchmark::DoNotOptimize(generator->generate(kBatch, kSize, kSize, gen).diffuse.data_ptr());
  }
  state.counters["samples"] =
      benchmark::Counter(double(state.iterations() * kBatch), benchmark::Counter::kIsRate);
  state.counters["cpu_ms"] = cpu_ms_per_sample(start, state.iterations() * kBatch);
}
BENCHMARK(BM_Generate)->DenseRange(0, 8)->Unit(benchmark::kMillisecond)->UseRealTime();

// The flash photo with camera effects alone, single-threaded.
void BM_FlashPhoto(benchmark::State& state) {
  at::set_num_threads(1);
  torch::NoGradGuard no_grad;
  at::Generator gen = make_cpu_generator(3);
  const Svbrdf maps = make_material_generator("plastic")->generate(kBatch, kSize, kSize, gen);
  const std::clock_t start = std::clock();
  for (auto _ : state) {
    benchmark::DoNotOptimize(simulate_flash_photo(maps, CameraEffects{}, gen).data_ptr());
  }
  state.counters["samples"] =
      benchmark::Counter(double(state.iterations() * kBatch), benchmark::Counter::kIsRate);
  state.counters["cpu_ms"] = cpu_ms_per_sample(start, state.iterations() * kBatch);
}
BENCHMARK(BM_FlashPhoto)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

int main(int argc, char** argv) {
  flashmat::keep_freed_memory(flashmat::FreedMemory::kKeepInOneArena);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
