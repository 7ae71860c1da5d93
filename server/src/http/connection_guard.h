// Private to the service: defences of cpp-httplib's thread-per-connection model against slow
// clients and floods.
//
// cpp-httplib 0.11 gives every connection a thread for as long as it stays open and only
// bounds each single read, so a client sending a header line every few seconds, a body a byte
// at a time, or simply keeping an idle keep-alive connection holds a thread indefinitely; a
// few dozen of them starve everyone else, health checks included. Here:
// - GuardedHttpServer serves each connection itself (one persistent buffered stream, so
//   pipelined requests keep their bytes) with a total deadline for the headers and a body
//   deadline that grows with the declared length at a minimum rate;
// - ConnectionTable records what every served connection is doing; when a new connection
//   finds no free thread, the connection that is doing least (an idle keep-alive, then the
//   oldest stalled header, then the slowest body below the minimum rate) is shut down to make
//   room (choose_victim is the policy);
// - AdmissionTaskQueue runs connections on a fixed pool, newest first, and answers a fast 503
//   (problem+json, Retry-After) to the oldest waiting one when no thread can be freed and
//   `backlog` connections already wait, instead of blocking the accept loop.
// Thread safety: one ConnectionTable per server, shared by its pool and its connections; every
// method is safe from any thread. A socket is only shut down by the table while its owner has
// it registered, so an evicted descriptor can never be a reused one.
#pragma once

#include <httplib.h>

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

namespace flashmat::server {

using SteadyClock = std::chrono::steady_clock;

// The values come from ServiceConfig (service.h), where their defaults are.
struct ConnectionLimits {
  std::chrono::milliseconds header_deadline{};  // first byte to the end of the headers
  std::chrono::milliseconds read_timeout{};     // any one wait for bytes
  std::chrono::milliseconds write_timeout{};    // any one wait to send
  std::chrono::milliseconds keep_alive_idle{};  // wait for the next request
  double min_body_rate = 1;                     // bytes/s a body must average
  size_t max_requests = 100;                    // per connection, then Connection: close
};

enum class ConnectionPhase {
  kIdle,     // between requests, waiting for the first byte of the next
  kHeaders,  // reading the request line and headers
  kRequest,  // headers parsed: reading the body or handling
};

// What the eviction policy sees of one served connection.
struct ConnectionView {
  size_t slot = 0;
  ConnectionPhase phase = ConnectionPhase::kIdle;
  bool waiting = false;  // blocked waiting for the client's bytes (not handling, not sending)
  SteadyClock::time_point since{};  // start of the phase
  uint64_t bytes = 0;               // received in the phase
};

// The slot to shut down so that a new connection gets a thread, or none. Only connections
// waiting for their client qualify: idle keep-alives first (oldest), then headers stalled for
// over 100 ms (oldest), then bodies older than a second averaging below the minimum rate
// (slowest). A connection being handled or sending a response is never chosen.
std::optional<size_t> choose_victim(const std::vector<ConnectionView>& connections,
                                    SteadyClock::time_point now, const ConnectionLimits& limits);

class ConnectionTable {
 public:
  explicit ConnectionTable(ConnectionLimits limits) : limits_(limits) {}

  const ConnectionLimits& limits() const { return limits_; }

  // Registers a served socket; returns its slot. release() before closing the socket.
  size_t add(int fd);
  void release(size_t slot);
  void set_phase(size_t slot, ConnectionPhase phase);
  void set_waiting(size_t slot, bool waiting);
  void add_bytes(size_t slot, uint64_t n);
  // Shuts down the socket choose_victim picks; false when none qualifies.
  bool evict_one();

 private:
  struct Entry {
    int fd = -1;  // -1: free slot
    ConnectionView view;
  };
  const ConnectionLimits limits_;
  mutable std::mutex mutex_;  // guards entries_ and free_
  std::vector<Entry> entries_;
  std::vector<size_t> free_;
};

// Called from the request handlers once the headers are parsed (pre-routing or 100-continue):
// the connection's body deadline starts, from its declared length (or `max_body` if none).
void connection_headers_parsed(const httplib::Request& req, size_t max_body);

// cpp-httplib's server with its per-connection loop replaced (see the top of this file).
// `overload_response` is the complete HTTP response of the fast 503.
class GuardedHttpServer : public httplib::Server {
 public:
  GuardedHttpServer(ConnectionTable& table, std::string overload_response)
      : table_(table), overload_response_(std::move(overload_response)) {}

 private:
  bool process_and_close_socket(socket_t sock) override;
  ConnectionTable& table_;
  const std::string overload_response_;
};

// The HTTP thread pool: `threads` threads and at most `backlog` connections waiting for one,
// served newest first; beyond, the one that waited longest (or with no backlog the new one)
// gets a fast 503 from one extra thread that never blocks on a client. That thread also
// keeps evicting (choose_victim) while connections wait.
class AdmissionTaskQueue : public httplib::TaskQueue {
 public:
  AdmissionTaskQueue(ConnectionTable& table, size_t threads, size_t backlog);
  void enqueue(std::function<void()> fn) override;
  void shutdown() override;

 private:
  void work();
  void reject_loop();

  ConnectionTable& table_;
  const size_t backlog_;
  std::mutex mutex_;  // guards everything below
  std::condition_variable wake_, wake_rejecter_;
  std::deque<std::function<void()>> jobs_, rejects_;
  size_t idle_;  // threads not serving a connection
  bool shutdown_ = false;
  std::vector<std::thread> threads_;
  std::thread rejecter_;
};

}  // namespace flashmat::server
