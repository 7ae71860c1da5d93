// Renderer throughput: megapixels per second for render_flash at 256x256, batch 8, forward only
// and forward + backward, on 1 and 2 intra-op threads. Run: build/bench/bench_render
#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include "flashmat/render.h"

namespace {

flashmat::Svbrdf random_maps(int64_t batch, int64_t size, bool grad) {
  at::manual_seed(1);
  flashmat::Svbrdf m = flashmat::constant_svbrdf(batch, size, size, 0.5, 0.5, 0.04);
  m.normal = at::randn({batch, 3, size, size}) * 0.2;
  m.normal.select(1, 2).add_(1.0);
  m.normal = m.normal / m.normal.norm(2, 1, true);
  m.diffuse = at::rand({batch, 3, size, size});
  m.roughness = at::rand({batch, 1, size, size});
  m.specular = at::rand({batch, 3, size, size}) * 0.1;
  for (at::Tensor* t : {&m.normal, &m.diffuse, &m.roughness, &m.specular}) t->requires_grad_(grad);
  return m;
}

void BM_RenderFlash(benchmark::State& state) {
  at::set_num_threads(state.range(0));
  const bool backward = state.range(1) != 0;
  const int64_t batch = 8, size = 256;
  flashmat::Svbrdf maps = random_maps(batch, size, backward);
  flashmat::FlashGeometry geometry;
  for (auto _ : state) {
    at::Tensor img = flashmat::render_flash(maps, geometry);
    if (backward) {
      img.sum().backward();
    }
    benchmark::DoNotOptimize(img.data_ptr());
  }
  state.counters["Mpix/s"] = benchmark::Counter(
      double(state.iterations()) * double(batch * size * size) / 1e6, benchmark::Counter::kIsRate);
}

BENCHMARK(BM_RenderFlash)
    ->ArgNames({"threads", "backward"})
    ->Args({1, 0})->Args({2, 0})->Args({1, 1})->Args({2, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
