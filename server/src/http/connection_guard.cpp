#include "http/connection_guard.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>

namespace flashmat::server {
namespace {

using std::chrono::milliseconds;

constexpr milliseconds kMinHeaderStall{100};   // a connection just handed a thread is spared
constexpr milliseconds kMinBodyAge{1000};      // a body's rate is judged after this
constexpr milliseconds kRejectLinger{1000};    // a refused client's bytes are drained this long
constexpr size_t kMaxRejectQueue = 256;        // refused connections waiting for their 503
constexpr size_t kMaxLingering = 1024;         // refused connections being drained
constexpr milliseconds kSupervisePeriod{50};    // while connections wait for a thread

class DeadlineStream;
thread_local DeadlineStream* t_stream = nullptr;  // the connection this thread serves

struct Lingering {
  int fd;
  SteadyClock::time_point until;
};
thread_local std::vector<Lingering>* t_lingering = nullptr;  // set on the rejecting thread
thread_local bool t_rejecting = false;

int remaining_ms(SteadyClock::time_point deadline, milliseconds cap) {
  auto left = std::chrono::duration_cast<milliseconds>(deadline - SteadyClock::now());
  return int(std::max<int64_t>(0, std::min(left, cap).count()));
}

void ip_and_port(const sockaddr_storage& addr, std::string& ip, int& port) {
  char text[INET6_ADDRSTRLEN] = {0};
  if (addr.ss_family == AF_INET) {
    const auto& a = reinterpret_cast<const sockaddr_in&>(addr);
    inet_ntop(AF_INET, &a.sin_addr, text, sizeof text);
    port = ntohs(a.sin_port);
  } else if (addr.ss_family == AF_INET6) {
    const auto& a = reinterpret_cast<const sockaddr_in6&>(addr);
    inet_ntop(AF_INET6, &a.sin6_addr, text, sizeof text);
    port = ntohs(a.sin6_port);
  }
  ip = text;
}

// One connection's socket for all its requests: buffered (so bytes of a pipelined request
// read ahead stay for it), every read bounded by the phase's deadline as well as the
// per-read timeout, and the table told when the thread waits for the client.
class DeadlineStream : public httplib::Stream {
 public:
  DeadlineStream(int fd, ConnectionTable& table, size_t slot)
      : fd_(fd), table_(table), slot_(slot), limits_(table.limits()) {}

  ConnectionPhase phase() const { return phase_; }
  void enter(ConnectionPhase phase, SteadyClock::time_point deadline) {
    phase_ = phase;
    deadline_ = deadline;
    table_.set_phase(slot_, phase);
  }
  ConnectionTable& table() { return table_; }
  // A read timed out or failed: cpp-httplib may still answer (400) and would keep the
  // connection for a next request; the connection ends instead.
  bool failed() const { return failed_; }

  // Waits for the first byte of the next request (or the end of the connection). A new
  // connection's wait is part of its headers (so it is not taken for an idle keep-alive).
  bool wait_for_request(bool first) {
    if (pos_ < len_) return true;
    const auto now = SteadyClock::now();
    if (first)
      enter(ConnectionPhase::kHeaders, now + limits_.header_deadline);
    else
      enter(ConnectionPhase::kIdle, now + limits_.keep_alive_idle);
    return wait(POLLIN, remaining_ms(deadline_, limits_.read_timeout));
  }

  bool is_readable() const override {
    return pos_ < len_ || wait(POLLIN, remaining_ms(deadline_, limits_.read_timeout));
  }
  bool is_writable() const override {
    return wait(POLLOUT, int(limits_.write_timeout.count()));
  }

  ssize_t read(char* ptr, size_t size) override {
    if (pos_ >= len_) {
      if (!wait(POLLIN, remaining_ms(deadline_, limits_.read_timeout))) {
        failed_ = true;
        return -1;
      }
      if (size >= sizeof buffer_) return received(::recv(fd_, ptr, size, 0));
      ssize_t n = received(::recv(fd_, buffer_, sizeof buffer_, 0));
      if (n <= 0) return n;
      pos_ = 0;
      len_ = size_t(n);
    }
    size_t n = std::min(size, len_ - pos_);
    std::memcpy(ptr, buffer_ + pos_, n);
    pos_ += n;
    return ssize_t(n);
  }

  ssize_t write(const char* ptr, size_t size) override {
    if (!is_writable()) return -1;
    return ::send(fd_, ptr, size, MSG_NOSIGNAL);
  }

  void get_remote_ip_and_port(std::string& ip, int& port) const override {
    sockaddr_storage addr{};
    socklen_t len = sizeof addr;
    if (getpeername(fd_, reinterpret_cast<sockaddr*>(&addr), &len) == 0) ip_and_port(addr, ip, port);
  }
  void get_local_ip_and_port(std::string& ip, int& port) const override {
    sockaddr_storage addr{};
    socklen_t len = sizeof addr;
    if (getsockname(fd_, reinterpret_cast<sockaddr*>(&addr), &len) == 0) ip_and_port(addr, ip, port);
  }
  socket_t socket() const override { return fd_; }

 private:
  // True when `events` are ready within `timeout_ms` (a hang-up or error counts: the read
  // that follows reports it).
  bool wait(short events, int timeout_ms) const {
    if (timeout_ms <= 0) return false;
    pollfd p{fd_, events, 0};
    if (events == POLLIN) table_.set_waiting(slot_, true);
    int r;
    do {
      r = ::poll(&p, 1, timeout_ms);
    } while (r < 0 && errno == EINTR);
    if (events == POLLIN) table_.set_waiting(slot_, false);
    return r > 0;
  }

  ssize_t received(ssize_t n) {
    if (n > 0)
      table_.add_bytes(slot_, uint64_t(n));
    else
      failed_ = true;
    return n;
  }

  const int fd_;
  ConnectionTable& table_;
  const size_t slot_;
  const ConnectionLimits limits_;
  ConnectionPhase phase_ = ConnectionPhase::kIdle;
  SteadyClock::time_point deadline_ = SteadyClock::now();
  bool failed_ = false;
  char buffer_[16384];
  size_t pos_ = 0, len_ = 0;
};

// The fast 503: drains what the client already sent, answers, and leaves the socket to the
// rejecting thread's linger list (closing at once with unread bytes would reset the
// connection and lose the answer).
void reject(int fd, const std::string& response) {
  char scratch[4096];
  for (int i = 0; i < 16 && ::recv(fd, scratch, sizeof scratch, MSG_DONTWAIT) > 0; ++i) {
  }
  (void)::send(fd, response.data(), response.size(), MSG_DONTWAIT | MSG_NOSIGNAL);
  ::shutdown(fd, SHUT_WR);
  if (t_lingering && t_lingering->size() < kMaxLingering)
    t_lingering->push_back({fd, SteadyClock::now() + kRejectLinger});
  else
    ::close(fd);
}

// Reads and discards refused clients' bytes; closes each at its end or after the linger.
void drain_lingering(std::vector<Lingering>& lingering) {
  if (lingering.empty()) return;
  std::vector<pollfd> fds;
  for (const auto& l : lingering) fds.push_back({l.fd, POLLIN, 0});
  ::poll(fds.data(), fds.size(), 0);
  const auto now = SteadyClock::now();
  std::vector<Lingering> kept;
  for (size_t i = 0; i < lingering.size(); ++i) {
    bool done = now >= lingering[i].until;
    if (!done && fds[i].revents) {
      char scratch[4096];
      ssize_t n = ::recv(lingering[i].fd, scratch, sizeof scratch, MSG_DONTWAIT);
      done = n == 0 || (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK);
    }
    if (done)
      ::close(lingering[i].fd);
    else
      kept.push_back(lingering[i]);
  }
  lingering.swap(kept);
}

}  // namespace

std::optional<size_t> choose_victim(const std::vector<ConnectionView>& connections,
                                    SteadyClock::time_point now, const ConnectionLimits& limits) {
  std::optional<size_t> idle, header, body;
  SteadyClock::time_point idle_since{}, header_since{};
  double body_rate = 0;
  for (const auto& c : connections) {
    if (!c.waiting) continue;
    const auto age = now - c.since;
    switch (c.phase) {
      case ConnectionPhase::kIdle:
        if (!idle || c.since < idle_since) idle = c.slot, idle_since = c.since;
        break;
      case ConnectionPhase::kHeaders:
        if (age >= kMinHeaderStall && (!header || c.since < header_since))
          header = c.slot, header_since = c.since;
        break;
      case ConnectionPhase::kRequest: {
        if (age < kMinBodyAge) break;
        double rate = double(c.bytes) / std::chrono::duration<double>(age).count();
        if (rate < limits.min_body_rate && (!body || rate < body_rate)) body = c.slot, body_rate = rate;
        break;
      }
    }
  }
  if (idle) return idle;
  if (header) return header;
  return body;
}

size_t ConnectionTable::add(int fd) {
  std::lock_guard<std::mutex> lock(mutex_);
  size_t slot;
  if (free_.empty()) {
    slot = entries_.size();
    entries_.emplace_back();
  } else {
    slot = free_.back();
    free_.pop_back();
  }
  entries_[slot].fd = fd;
  entries_[slot].view = ConnectionView{slot, ConnectionPhase::kIdle, false, SteadyClock::now(), 0};
  return slot;
}

void ConnectionTable::release(size_t slot) {
  std::lock_guard<std::mutex> lock(mutex_);
  entries_[slot].fd = -1;
  free_.push_back(slot);
}

void ConnectionTable::set_phase(size_t slot, ConnectionPhase phase) {
  std::lock_guard<std::mutex> lock(mutex_);
  ConnectionView& v = entries_[slot].view;
  v.phase = phase;
  v.since = SteadyClock::now();
  v.bytes = 0;
}

void ConnectionTable::set_waiting(size_t slot, bool waiting) {
  std::lock_guard<std::mutex> lock(mutex_);
  entries_[slot].view.waiting = waiting;
}

void ConnectionTable::add_bytes(size_t slot, uint64_t n) {
  std::lock_guard<std::mutex> lock(mutex_);
  entries_[slot].view.bytes += n;
}

bool ConnectionTable::evict_one() {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<ConnectionView> views;
  for (const auto& e : entries_)
    if (e.fd >= 0) views.push_back(e.view);
  std::optional<size_t> victim = choose_victim(views, SteadyClock::now(), limits_);
  if (!victim) return false;
  Entry& e = entries_[*victim];
  ::shutdown(e.fd, SHUT_RDWR);  // its thread wakes, reads the end and closes it
  e.view.waiting = false;       // not chosen twice
  return true;
}

void connection_headers_parsed(const httplib::Request& req, size_t max_body) {
  DeadlineStream* stream = t_stream;
  if (!stream || stream->phase() != ConnectionPhase::kHeaders) return;
  double length = 0;
  if (req.has_header("Content-Length"))
    length = std::strtod(req.get_header_value("Content-Length").c_str(), nullptr);
  else if (req.has_header("Transfer-Encoding"))
    length = double(max_body);
  length = std::clamp(length, 0.0, double(max_body));
  const ConnectionLimits& limits = stream->table().limits();
  auto allowance = std::chrono::duration_cast<SteadyClock::duration>(
      std::chrono::duration<double>(length / limits.min_body_rate));
  stream->enter(ConnectionPhase::kRequest, SteadyClock::now() + limits.read_timeout + allowance);
}

bool GuardedHttpServer::process_and_close_socket(socket_t sock) {
  if (t_rejecting) {
    reject(sock, overload_response_);
    return true;
  }
  const ConnectionLimits& limits = table_.limits();
  const size_t slot = table_.add(sock);
  bool ok = false;
  {
    DeadlineStream stream(sock, table_, slot);
    t_stream = &stream;
    for (size_t n = 0; n < limits.max_requests && is_running(); ++n) {
      if (!stream.wait_for_request(n == 0)) break;
      if (n > 0)  // a new connection's wait already started its headers' deadline
        stream.enter(ConnectionPhase::kHeaders, SteadyClock::now() + limits.header_deadline);
      bool closed = false;
      ok = process_request(stream, n + 1 == limits.max_requests, closed, nullptr);
      if (!ok || closed || stream.failed()) break;
    }
    t_stream = nullptr;
  }
  table_.release(slot);  // from here on the table cannot shut this descriptor down
  ::shutdown(sock, SHUT_RDWR);
  ::close(sock);
  return ok;
}

AdmissionTaskQueue::AdmissionTaskQueue(ConnectionTable& table, size_t threads, size_t backlog)
    : table_(table), backlog_(backlog), idle_(threads) {
  for (size_t i = 0; i < threads; ++i) threads_.emplace_back([this] { work(); });
  rejecter_ = std::thread([this] { reject_loop(); });
}

void AdmissionTaskQueue::enqueue(std::function<void()> fn) {
  std::unique_lock<std::mutex> lock(mutex_);
  bool stopping = shutdown_;
  if (!stopping) {
    bool queue = idle_ > jobs_.size();
    if (!queue) {
      lock.unlock();
      // No free thread: make one by ending the connection doing least; it frees up as soon
      // as that connection's thread sees the shutdown.
      bool evicted = table_.evict_one();
      lock.lock();
      queue = evicted || jobs_.size() < backlog_ || shutdown_;
    }
    if (!queue && !jobs_.empty() && rejects_.size() < kMaxRejectQueue) {
      // The backlog is full: the connection that has waited longest is refused instead.
      rejects_.push_back(std::move(jobs_.front()));
      jobs_.pop_front();
      wake_rejecter_.notify_one();
      queue = true;
    }
    if (queue) {
      jobs_.push_back(std::move(fn));
      wake_.notify_one();
      if (jobs_.size() > idle_) wake_rejecter_.notify_one();  // it keeps making room
      return;
    }
    if (rejects_.size() < kMaxRejectQueue) {
      rejects_.push_back(std::move(fn));
      wake_rejecter_.notify_one();
      return;
    }
  }
  lock.unlock();
  // Shut down (the connection still has to be closed; it sees a stopped server) or too many
  // refusals pending: answered and closed here, without lingering.
  t_rejecting = !stopping;
  fn();
  t_rejecting = false;
}

void AdmissionTaskQueue::shutdown() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    shutdown_ = true;
  }
  wake_.notify_all();
  wake_rejecter_.notify_all();
  for (auto& t : threads_) t.join();
  rejecter_.join();
}

void AdmissionTaskQueue::work() {
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    wake_.wait(lock, [&] { return !jobs_.empty() || shutdown_; });
    if (jobs_.empty()) return;  // shut down and drained
    // Newest first: under overload the connection that just arrived (a health check, the
    // one an eviction made room for) is served before older ones nobody may be waiting on.
    std::function<void()> fn = std::move(jobs_.back());
    jobs_.pop_back();
    --idle_;
    lock.unlock();
    fn();
    fn = nullptr;
    lock.lock();
    ++idle_;
  }
}

void AdmissionTaskQueue::reject_loop() {
  std::vector<Lingering> lingering;
  t_lingering = &lingering;
  t_rejecting = true;
  for (;;) {
    std::deque<std::function<void()>> batch;
    size_t waiting = 0;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      auto ready = [&] { return !rejects_.empty() || shutdown_; };
      if (lingering.empty() && jobs_.size() <= idle_)
        wake_rejecter_.wait(lock, [&] { return ready() || jobs_.size() > idle_; });
      else
        wake_rejecter_.wait_for(lock, kSupervisePeriod, ready);
      if (shutdown_ && rejects_.empty()) break;
      batch.swap(rejects_);
      waiting = jobs_.size() > idle_ ? jobs_.size() - idle_ : 0;
    }
    for (auto& fn : batch) fn();
    drain_lingering(lingering);
    // Connections still waiting for a thread: keep taking threads from the connections doing
    // least, not only when a new one arrives (a waiting health check would otherwise wait
    // for the next arrival).
    for (size_t i = 0; i < waiting && table_.evict_one(); ++i) {
    }
  }
  for (const auto& l : lingering) ::close(l.fd);
  t_lingering = nullptr;
}

}  // namespace flashmat::server
