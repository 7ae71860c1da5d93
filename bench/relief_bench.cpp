// Relief benchmarks: the height integrated from a normal map and its ambient occlusion, at the
// sizes of high-resolution captures (the height/AO downloads and `flashmat capture`). Example:
//   bench_relief --benchmark_min_time=2
#include <random>

#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>

#include "flashmat/export/relief.h"

namespace flashmat {
namespace {

cv::Mat random_normals(int side) {
  std::mt19937 rng(7);
  std::normal_distribution<float> tilt(0.f, 0.2f);
  cv::Mat n(side, side, CV_32FC3);
  for (int y = 0; y < side; ++y)
    for (int x = 0; x < side; ++x) {
      const cv::Vec3f v(tilt(rng), tilt(rng), 1.f);
      n.at<cv::Vec3f>(y, x) = v / float(cv::norm(v));
    }
  return n;
}

// Arg: side in texels.
void BM_HeightFromNormals(benchmark::State& state) {
  const cv::Mat normals = random_normals(int(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(height_from_normals(normals).data);
}
BENCHMARK(BM_HeightFromNormals)->Arg(256)->Arg(1024)->Arg(2048)->Unit(benchmark::kMillisecond)
    ->UseRealTime();

void BM_AmbientOcclusion(benchmark::State& state) {
  const int side = int(state.range(0));
  const cv::Mat height = height_from_normals(random_normals(side));
  for (auto _ : state) benchmark::DoNotOptimize(ambient_occlusion(height, 2.0 / side).data);
}
BENCHMARK(BM_AmbientOcclusion)->Arg(256)->Arg(1024)->Arg(2048)->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace flashmat

BENCHMARK_MAIN();
