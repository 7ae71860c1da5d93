#include "flashmat/server/job_queue.h"

namespace flashmat::server {

bool JobQueue::try_reserve() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (closed_ || ids_.size() + reserved_ >= capacity_) return false;
  ++reserved_;
  return true;
}

void JobQueue::cancel_reservation() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (reserved_ > 0) --reserved_;
}

void JobQueue::push_reserved(std::string id) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (reserved_ > 0) --reserved_;
    ids_.push_back(std::move(id));
  }
  ready_.notify_one();
}

void JobQueue::push_recovered(std::string id) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    ids_.push_back(std::move(id));
  }
  ready_.notify_one();
}

std::optional<std::string> JobQueue::pop() {
  std::unique_lock<std::mutex> lock(mutex_);
  ready_.wait(lock, [&] { return closed_ || !ids_.empty(); });
  if (closed_) return std::nullopt;
  std::string id = std::move(ids_.front());
  ids_.pop_front();
  return id;
}

void JobQueue::close() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    closed_ = true;
  }
  ready_.notify_all();
}

size_t JobQueue::depth() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return ids_.size();
}

}  // namespace flashmat::server
