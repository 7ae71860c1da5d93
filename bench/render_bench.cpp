// Renderer throughput: megapixels per second for the flash render at 256x256, batch 8, forward
// only and forward + backward, on 1 and 2 intra-op threads, for the fused kernels and for the
// tensor-op path (the baseline, measured in the same run). Memory is kept as flashmat-train
// keeps it (no mmap, no trim), so freshly touched pages do not dominate the backward pass.
// Run: build/bench/bench_render
#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include "flashmat/base/memory.h"
#include "flashmat/model/network.h"
#include "flashmat/render/render.h"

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
  const bool backward = state.range(1) != 0, tensor_ops = state.range(2) != 0;
  flashmat::keep_freed_memory();  // as flashmat-train does
  const int64_t batch = 8, size = 256;
  flashmat::Svbrdf maps = random_maps(batch, size, backward);
  flashmat::FlashGeometry geometry;
  const flashmat::Light light = geometry.flash(batch, maps.diffuse.options());
  const flashmat::Camera camera = geometry.camera(batch, maps.diffuse.options());
  for (auto _ : state) {
    at::Tensor img = tensor_ops ? flashmat::render_tensor_ops(maps, light, camera)
                                : flashmat::render(maps, light, camera);
    if (backward) {
      img.sum().backward();
    }
    benchmark::DoNotOptimize(img.data_ptr());
  }
  state.counters["Mpix/s"] = benchmark::Counter(
      double(state.iterations()) * double(batch * size * size) / 1e6, benchmark::Counter::kIsRate);
}

BENCHMARK(BM_RenderFlash)
    ->ArgNames({"threads", "backward", "tensor_ops"})
    ->ArgsProduct({{1, 2}, {0, 1}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
