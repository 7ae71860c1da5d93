#include "jobs/job_queue.h"

namespace flashmat::server {

bool JobQueue::try_reserve(int64_t queued) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (closed_ || static_cast<size_t>(queued < 0 ? 0 : queued) + reserved_ >= capacity_)
    return false;
  ++reserved_;
  return true;
}

void JobQueue::cancel_reservation() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (reserved_ > 0) --reserved_;
}

void JobQueue::commit_reservation() {
  cancel_reservation();
  notify();
}

void JobQueue::notify() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    // Busy workers claim again before they wait: a backlog of wake-ups only costs empty
    // claims, so a few are enough.
    if (wakeups_ < kMaxWakeups) ++wakeups_;
  }
  ready_.notify_one();
}

bool JobQueue::wait(std::chrono::milliseconds timeout) {
  std::unique_lock<std::mutex> lock(mutex_);
  ready_.wait_for(lock, timeout, [&] { return closed_ || wakeups_ > 0; });
  if (closed_) return false;
  if (wakeups_ > 0) --wakeups_;
  return true;
}

void JobQueue::close() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    closed_ = true;
  }
  ready_.notify_all();
}

bool JobQueue::closed() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return closed_;
}

}  // namespace flashmat::server
