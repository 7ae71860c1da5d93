// Network benchmarks: inference at 256x256 through the Predictor (the service's path) and one
// training step at batch 8, for the paper's width (1.0) and smaller ones, fp32 and bf16, on 1
// and 2 intra-op threads. Peak resident memory (ru_maxrss, whole process so far) is reported
// as a counter. Example:
//   bench_nn --benchmark_filter='Inference' --benchmark_min_time=3
// FLASHMAT_BENCH_NO_KEEP_MEMORY=1 runs the inference without the allocator setting of
// PredictorOptions::keep_memory (run it in its own process: that setting is process-wide).
// FLASHMAT_BENCH_MODEL=FILE times that weights file in place of the shipped model (a candidate
// before it ships).
#include <sys/resource.h>

#include <chrono>
#include <cstdlib>

#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include "flashmat/base/memory.h"
#include "flashmat/model/inference.h"
#include "flashmat/model/network.h"
#include "flashmat/synth/synth.h"
#include "flashmat/train/loss.h"

namespace flashmat {
namespace {

double peak_rss_mb() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return ru.ru_maxrss / 1024.0;
}

// Times predict() on one random 256x256 photo after a warm-up (oneDNN kernels, allocator).
void time_predictions(benchmark::State& state, const Predictor& predictor) {
  auto gen = make_cpu_generator(1);
  const at::Tensor x = at::rand({1, 3, 256, 256}, gen);
  predictor.predict(x);
  for (auto _ : state) {
    benchmark::DoNotOptimize(predictor.predict(x).maps.diffuse.data_ptr());
  }
  state.counters["peak_rss_MB"] = peak_rss_mb();
}

// Args: width in thousandths, threads, bf16.
void BM_Inference256(benchmark::State& state) {
  PredictorOptions o;
  o.model_path = "/nonexistent/bench.safetensors";
  o.allow_untrained = true;
  o.untrained_width = state.range(0) / 1000.0;
  o.threads = static_cast<int>(state.range(1));
  o.bf16 = state.range(2) != 0;
  o.keep_memory = std::getenv("FLASHMAT_BENCH_NO_KEEP_MEMORY") == nullptr;
  o.symmetries = 1;  // the network itself, one pass
  time_predictions(state, *Predictor::load(o));
}
BENCHMARK(BM_Inference256)
    ->ArgNames({"width_milli", "threads", "bf16"})
    ->ArgsProduct({{1000, 500, 250}, {1, 2}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// The shipped model (models/default.safetensors, or FLASHMAT_BENCH_MODEL) as the service runs
// it. Args: threads, bf16, symmetries (forward passes averaged over turned photos).
void BM_InferenceDefaultModel(benchmark::State& state) {
  PredictorOptions o;
  if (const char* model = std::getenv("FLASHMAT_BENCH_MODEL")) o.model_path = model;
  o.threads = static_cast<int>(state.range(0));
  o.bf16 = state.range(1) != 0;
  o.symmetries = static_cast<int>(state.range(2));
  std::unique_ptr<Predictor> predictor;
  try {
    predictor = Predictor::load(o);
  } catch (const std::exception& e) {
    state.SkipWithError(e.what());
    return;
  }
  time_predictions(state, *predictor);
}
BENCHMARK(BM_InferenceDefaultModel)
    ->ArgNames({"threads", "bf16", "symmetries"})
    ->ArgsProduct({{1, 2}, {0, 1}, {1, 2, 4}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// The edge mending inference applies to every prediction (svbrdf.h mend_edge_texels: the
// outer ring replaced, the outer kEdgeLevelRings rings levelled), at 256 px on 2 threads, to
// compare with BM_InferenceDefaultModel's passes in the same run.
void BM_MendEdgeTexels256(benchmark::State& state) {
  at::set_num_threads(2);
  auto gen = make_cpu_generator(5);
  Svbrdf maps{unit_length(at::rand({1, 3, 256, 256}, gen) - 0.5), at::rand({1, 3, 256, 256}, gen),
              at::rand({1, 1, 256, 256}, gen), at::rand({1, 3, 256, 256}, gen)};
  for (auto _ : state) benchmark::DoNotOptimize(mend_edge_texels(maps).diffuse.data_ptr());
}
BENCHMARK(BM_MendEdgeTexels256)->Unit(benchmark::kMillisecond)->UseRealTime();

// Accuracy of bf16 autocast against float32 on the same random-weight network and input:
// max and mean absolute difference of the decoded maps in [0,1] units (normal as (n+1)/2).
// Arg: width in thousandths.
void BM_Bf16Accuracy(benchmark::State& state) {
  at::set_num_threads(2);
  NetworkConfig c;
  c.width = state.range(0) / 1000.0;
  UNet net(c);
  net->eval();
  auto gen = make_cpu_generator(3);
  const at::Tensor x = at::rand({1, 3, 256, 256}, gen);
  at::NoGradGuard no_grad;
  at::Tensor diff;
  for (auto _ : state) {
    const at::Tensor fp32 = to_unit_interval(net->predict(x, false));
    at::Tensor bf16;
    {
      ScopedCpuAutocast autocast(true);
      bf16 = to_unit_interval(net->predict(x, false));
    }
    diff = (fp32 - bf16).abs();
  }
  state.counters["max_abs_diff"] = diff.max().item<double>();
  state.counters["mean_abs_diff"] = diff.mean().item<double>();
  state.counters["diffuse_max_abs_diff"] = diff.narrow(1, 3, 3).max().item<double>();
  state.counters["normal_max_abs_diff"] = diff.narrow(1, 0, 3).max().item<double>();
}
BENCHMARK(BM_Bf16Accuracy)
    ->ArgNames({"width_milli"})
    ->Arg(1000)
    ->Arg(500)
    ->Iterations(1)
    ->Unit(benchmark::kMillisecond);

// Args: width in thousandths, threads, bf16, resolution (depth 8 at 256, 7 at 128). One Adam
// step at batch 8 with the paper loss; samples/s = 8 / step time.
void BM_TrainStep(benchmark::State& state) {
  at::set_num_threads(static_cast<int>(state.range(1)));
  keep_freed_memory();  // as flashmat-train does; else the result depends on earlier benchmarks
  const bool bf16 = state.range(2) != 0;
  const int64_t size = state.range(3);
  NetworkConfig c;
  c.width = state.range(0) / 1000.0;
  c.depth = size >= 256 ? 8 : 7;
  UNet net(c);
  net->train();
  torch::optim::Adam adam(net->parameters(), torch::optim::AdamOptions(2e-5).betas({0.5, 0.999}));
  auto gen = make_cpu_generator(2);
  const at::Tensor x = at::rand({8, 3, size, size}, gen);
  const Svbrdf target = constant_svbrdf(8, size, size, 0.4, 0.5, 0.04);
  auto step = [&] {
    adam.zero_grad();
    at::Tensor prediction;
    {
      ScopedCpuAutocast autocast(bf16);
      prediction = net->forward_linear(x);
    }
    at::Tensor loss = training_loss(decode_network(prediction), target, {}, gen);
    loss.backward();
    adam.step();
    return loss.item<double>();
  };
  step();  // warm-up
  for (auto _ : state) benchmark::DoNotOptimize(step());
  state.counters["peak_rss_MB"] = peak_rss_mb();
  state.counters["samples_per_s"] =
      benchmark::Counter(8.0 * double(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_TrainStep)
    ->ArgNames({"width_milli", "threads", "bf16", "size"})
    ->Args({1000, 2, 0, 256})
    ->Args({1000, 2, 1, 256})
    ->Args({250, 1, 1, 128})
    ->Args({250, 2, 1, 128})
    ->Args({250, 2, 1, 256})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(2);

// Where one step of the shipped schedule's stage 2 goes (width 0.25, depth 7, 256 px, bf16,
// mixed loss, procedural batch of 8): counters in ms per step for the generator, the network
// forward, the loss forward (9 renders of prediction and ground truth), the backward pass and
// Adam. Args: threads, channels_last (1: weights and photos in NHWC memory order).
void BM_TrainStepParts(benchmark::State& state) {
  using Clock = std::chrono::steady_clock;
  auto ms = [](Clock::time_point t) {
    return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
  };
  at::set_num_threads(static_cast<int>(state.range(0)));
  keep_freed_memory();  // as flashmat-train does (without it a step is ~3x slower here)
  NetworkConfig c;
  c.width = 0.25;
  c.depth = 7;
  UNet net(c);
  net->initialize(1);
  net->train();
  const bool nhwc = state.range(1) != 0;
  if (nhwc)
    for (auto& p : net->parameters())
      if (p.dim() == 4) p.set_data(p.data().contiguous(at::MemoryFormat::ChannelsLast));
  torch::optim::Adam adam(net->parameters(), torch::optim::AdamOptions(2e-4).betas({0.5, 0.999}));
  SynthConfig sc;
  sc.size = 256;
  Synthesizer synth(sc);
  auto data_gen = make_cpu_generator(2), loss_gen = make_cpu_generator(3);
  RenderingLossOptions mixed;
  mixed.map_weight = 0.1;
  double parts[5] = {0, 0, 0, 0, 0};
  auto step = [&](bool timed) {
    auto t = Clock::now();
    SynthesisBatch b = synth.next(8, data_gen);
    const double data = ms(t);
    t = Clock::now();
    at::Tensor encoded;
    {
      ScopedCpuAutocast autocast(true);
      encoded = net->forward_linear(
          nhwc ? b.photo.contiguous(at::MemoryFormat::ChannelsLast) : b.photo);
    }
    const double forward = ms(t);
    t = Clock::now();
    at::Tensor loss = training_loss(decode_network(encoded), b.maps, mixed, loss_gen);
    const double loss_ms = ms(t);
    t = Clock::now();
    adam.zero_grad();
    loss.backward();
    const double backward = ms(t);
    t = Clock::now();
    adam.step();
    const double update = ms(t);
    if (timed) {
      const double now[5] = {data, forward, loss_ms, backward, update};
      for (int i = 0; i < 5; ++i) parts[i] += now[i];
    }
  };
  step(false);  // warm-up
  for (auto _ : state) step(true);
  const double n = double(state.iterations());
  const char* names[5] = {"data_ms", "forward_ms", "loss_ms", "backward_ms", "adam_ms"};
  for (int i = 0; i < 5; ++i) state.counters[names[i]] = parts[i] / n;
}
BENCHMARK(BM_TrainStepParts)
    ->ArgNames({"threads", "channels_last"})
    ->Args({1, 0})
    ->Args({1, 1})
    ->Args({2, 0})
    ->Args({2, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->Iterations(6);

}  // namespace
}  // namespace flashmat

BENCHMARK_MAIN();
