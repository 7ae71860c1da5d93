// Private to the stores: a bounded pool of database connections, used by the SQLite store
// (sqlite.h) and the PostgreSQL store (pg.h) alike.
//
// At most `max_open` connections exist at once (each holds sockets or file descriptors and
// caches); acquire() waits up to `wait` for one to come back, then calls the exhausted hook,
// which throws. At most `max_idle` are kept when returned. A connection is checked twice: when
// it comes back (`keep`: not broken, not left inside a transaction) and when an idle one is
// handed out again (`usable`: the server may have closed it meanwhile); one that fails either
// is closed, outside the lock, and its slot freed.
// Thread safety: acquire() and the leases' destructors are safe from any thread; a Lease, and
// the connection it holds, belongs to one thread at a time.
#pragma once

#include <chrono>
#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

namespace flashmat::server {

template <typename Conn>
class ConnectionPool {
 public:
  // How long acquire() waits for a connection to come back (for SQLite also its busy
  // timeout): longer than any statement the stores run holds one.
  static constexpr std::chrono::milliseconds kDefaultWait{10000};

  struct Hooks {
    std::function<std::unique_ptr<Conn>()> open;  // throws when it cannot connect
    std::function<bool(Conn&)> keep = [](Conn&) { return true; };
    std::function<bool(Conn&)> usable = [](Conn&) { return true; };
    std::function<void(const std::string& why)> exhausted;  // throws
  };

  ConnectionPool(size_t max_open, size_t max_idle, std::chrono::milliseconds wait, Hooks hooks)
      : max_open_(max_open > 0 ? max_open : 1),
        max_idle_(max_idle),
        wait_(wait),
        hooks_(std::move(hooks)) {}

  class Lease {
   public:
    Lease(ConnectionPool& pool, std::unique_ptr<Conn> c) : pool_(&pool), c_(std::move(c)) {}
    Lease(Lease&&) = default;
    ~Lease() {
      if (c_) pool_->release(std::move(c_));
    }
    Conn& operator*() { return *c_; }
    Conn* operator->() { return c_.get(); }

   private:
    ConnectionPool* pool_;
    std::unique_ptr<Conn> c_;
  };

  Lease acquire() {
    auto deadline = std::chrono::steady_clock::now() + wait_;
    for (;;) {
      std::unique_ptr<Conn> c;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        if (!returned_.wait_until(lock, deadline,
                                  [&] { return !idle_.empty() || open_ < max_open_; })) {
          lock.unlock();
          hooks_.exhausted("no free database connection after " + std::to_string(wait_.count()) +
                           " ms (" + std::to_string(max_open_) + " in use)");
        }
        if (idle_.empty()) {
          ++open_;  // reserved: connected below, outside the lock
          break;
        }
        c = std::move(idle_.back());
        idle_.pop_back();
      }
      if (hooks_.usable(*c)) return Lease(*this, std::move(c));
      c.reset();  // closed meanwhile: try the next idle one, or connect afresh
      std::lock_guard<std::mutex> lock(mutex_);
      --open_;
    }
    try {
      return Lease(*this, hooks_.open());
    } catch (...) {
      std::lock_guard<std::mutex> lock(mutex_);
      --open_;
      returned_.notify_one();
      throw;
    }
  }

 private:
  void release(std::unique_ptr<Conn> c) {
    if (hooks_.keep(*c)) {
      std::lock_guard<std::mutex> lock(mutex_);
      if (idle_.size() < max_idle_) idle_.push_back(std::move(c));
    }
    if (c) {
      c.reset();  // not kept: closed outside the lock, then its slot is free
      std::lock_guard<std::mutex> lock(mutex_);
      --open_;
    }
    returned_.notify_one();
  }

  const size_t max_open_, max_idle_;
  const std::chrono::milliseconds wait_;
  const Hooks hooks_;
  std::mutex mutex_;  // guards idle_ and open_
  std::condition_variable returned_;
  std::vector<std::unique_ptr<Conn>> idle_;
  size_t open_ = 0;  // leased + idle + being opened
};

}  // namespace flashmat::server
