// Shared helpers for the map I/O tests: scratch folders, random maps, error codes.
#pragma once

#include <ATen/ATen.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>

#include "flashmat/base/error.h"
#include "flashmat/maps/svbrdf.h"

namespace flashmat::test {

// A fresh folder under the system temp dir, removed with everything in it on destruction.
class ScratchDir {
 public:
  ScratchDir() {
    static std::atomic<int> counter{0};
    path_ = std::filesystem::temp_directory_path() /
            ("flashmat_maps_test_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    std::filesystem::create_directories(path_);
  }
  ~ScratchDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

inline std::optional<ErrorCode> error_code_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.code();
  }
  return std::nullopt;
}

// Random but plausible maps: normals within ~70 degrees of +z, values across [0,1].
inline Svbrdf random_maps(int64_t height, int64_t width, uint64_t seed) {
  at::Generator gen = at::detail::createCPUGenerator(seed);
  auto uniform = [&](int64_t c, double lo, double hi) {
    return at::empty({1, c, height, width}).uniform_(lo, hi, gen);
  };
  at::Tensor normal = at::cat({uniform(2, -1.0, 1.0), uniform(1, 0.35, 1.0)}, 1);
  normal = normal / normal.norm(2, 1, true);
  return {normal, uniform(3, 0.0, 1.0), uniform(1, 0.0, 1.0), uniform(3, 0.0, 1.0)};
}

inline double max_abs_diff(const at::Tensor& a, const at::Tensor& b) {
  return (a - b).abs().max().item<double>();
}

}  // namespace flashmat::test
