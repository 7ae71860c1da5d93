// Private to the service: the memory that photo decodes at upload may hold at once.
//
// Every HTTP thread can be validating an upload, and a decode's memory follows its pixels,
// not its file size (a 300 KB 16-bit PNG of 7000x7000 decodes to ~900 MB of buffers). A
// DecodeBudget hands out leases in bytes: an upload estimates its decode from the header,
// waits for that much, and is refused (503 overloaded) if it does not come in time. A request
// larger than the whole budget waits for all of it, so any photo under the pixel limit can
// still be decoded, alone.
// Thread safety: all methods may be called from any thread.
#pragma once

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>

namespace flashmat::server {

class DecodeBudget {
 public:
  explicit DecodeBudget(int64_t bytes) : total_(std::max<int64_t>(1, bytes)), free_(total_) {}

  // Releases its bytes when destroyed; empty when the budget did not come in time.
  class Lease {
   public:
    Lease() = default;
    Lease(DecodeBudget* budget, int64_t bytes) : budget_(budget), bytes_(bytes) {}
    Lease(Lease&& o) noexcept : budget_(o.budget_), bytes_(o.bytes_) { o.budget_ = nullptr; }
    Lease& operator=(Lease&& o) noexcept {
      std::swap(budget_, o.budget_);
      std::swap(bytes_, o.bytes_);
      return *this;
    }
    ~Lease() {
      if (budget_) budget_->release(bytes_);
    }
    explicit operator bool() const { return budget_ != nullptr; }

   private:
    DecodeBudget* budget_ = nullptr;
    int64_t bytes_ = 0;
  };

  Lease acquire(int64_t bytes, std::chrono::milliseconds wait) {
    bytes = std::clamp<int64_t>(bytes, 0, total_);
    std::unique_lock<std::mutex> lock(mutex_);
    if (!freed_.wait_for(lock, wait, [&] { return free_ >= bytes; })) return {};
    free_ -= bytes;
    return Lease(this, bytes);
  }

  int64_t available() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return free_;
  }

  // Bytes a decode of a width x height photo holds at its peak: the decoded source (up to 16
  // bits x 4 channels) and its float RGB copy.
  static int64_t estimate(int width, int height) {
    return int64_t(width) * int64_t(height) * (8 + 12);
  }

 private:
  void release(int64_t bytes) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      free_ += bytes;
    }
    freed_.notify_all();
  }

  const int64_t total_;
  mutable std::mutex mutex_;  // guards free_
  std::condition_variable freed_;
  int64_t free_;
};

}  // namespace flashmat::server
