// The bounded queue between the HTTP threads (producers) and the inference workers
// (consumers). Capacity applies to new uploads only: a producer first reserves a slot (the
// upload is refused with 503 when none is free), then stores the capture durably, then pushes.
// Work recovered at startup is pushed regardless of capacity: nothing accepted is dropped.
//
// Thread safety: all methods are safe for concurrent use; one mutex guards everything.
#pragma once

#include <condition_variable>
#include <cstddef>
#include <deque>
#include <mutex>
#include <optional>
#include <string>

namespace flashmat::server {

class JobQueue {
 public:
  explicit JobQueue(size_t capacity) : capacity_(capacity) {}

  bool try_reserve();  // false when queued + reserved >= capacity, or closed
  void cancel_reservation();
  void push_reserved(std::string id);
  void push_recovered(std::string id);

  // Blocks until an id is available or the queue is closed (then nullopt, even with items
  // left: they stay queued in the database for the next start).
  std::optional<std::string> pop();
  void close();

  size_t depth() const;  // queued ids, not counting reservations
  size_t capacity() const { return capacity_; }

 private:
  const size_t capacity_;
  mutable std::mutex mutex_;
  std::condition_variable ready_;
  std::deque<std::string> ids_;
  size_t reserved_ = 0;
  bool closed_ = false;
};

}  // namespace flashmat::server
