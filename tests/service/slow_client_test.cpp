// Slow clients, idle keep-alives, pipelining and overload against a real server on loopback
// (connection_guard.h). Each test holds every HTTP thread of a small server with clients that
// send slowly or not at all, then checks that a health check still gets through, or that a
// connection beyond capacity gets a fast 503. Client-side timeouts bound every wait.
#include <gtest/gtest.h>
#include <poll.h>

#include <atomic>
#include <memory>
#include <thread>

#include "http/connection_guard.h"
#include "test_support.h"

namespace flashmat::test {
namespace {

using namespace std::chrono_literals;

// A raw loopback connection that sends what it is told, when it is told.
class RawConnection {
 public:
  explicit RawConnection(int port) : fd_(socket(AF_INET, SOCK_STREAM, 0)) {
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_port = htons(static_cast<uint16_t>(port));
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    connected_ = connect(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0;
  }
  ~RawConnection() { close(fd_); }
  bool connected() const { return connected_; }
  bool send_text(const std::string& text) {
    return ::send(fd_, text.data(), text.size(), MSG_NOSIGNAL) == ssize_t(text.size());
  }
  // True once the server has closed (or reset) the connection, waiting at most `timeout`.
  bool closed_within(std::chrono::milliseconds timeout) {
    auto deadline = std::chrono::steady_clock::now() + timeout;
    char buf[4096];
    while (std::chrono::steady_clock::now() < deadline) {
      pollfd p{fd_, POLLIN, 0};
      if (poll(&p, 1, 50) <= 0) continue;
      ssize_t n = recv(fd_, buf, sizeof buf, 0);
      if (n <= 0) return true;
    }
    return false;
  }

 private:
  int fd_;
  bool connected_ = false;
};

// Keeps `count` connections dribbling a request (`head`, then `drip` every `interval`) until
// destroyed or `max_time` passes.
class Dribblers {
 public:
  Dribblers(int port, int count, std::string head, std::string drip,
            std::chrono::milliseconds interval, std::chrono::seconds max_time = 20s) {
    for (int i = 0; i < count; ++i) {
      connections_.push_back(std::make_unique<RawConnection>(port));
      connections_.back()->send_text(head);
    }
    thread_ = std::thread([=] {
      auto end = std::chrono::steady_clock::now() + max_time;
      while (!stop_ && std::chrono::steady_clock::now() < end) {
        std::this_thread::sleep_for(interval);
        for (auto& c : connections_) c->send_text(drip);
      }
    });
  }
  ~Dribblers() {
    stop_ = true;
    thread_.join();
  }

 private:
  std::vector<std::unique_ptr<RawConnection>> connections_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

// Sends `drip` every 200 ms (at most 40 times); true once the server closed the connection,
// within 5 s.
bool closed_while_dripping(RawConnection& c, const std::string& drip) {
  std::atomic<bool> stop{false};
  std::thread dripper([&] {
    for (int i = 0; i < 40 && !stop; ++i) {
      std::this_thread::sleep_for(200ms);
      c.send_text(drip);
    }
  });
  bool closed = c.closed_within(5s);
  stop = true;
  dripper.join();
  return closed;
}

ServerSetup small_server(int threads, size_t backlog) {
  ServerSetup setup;
  setup.config.http_threads = threads;
  setup.config.http_backlog = backlog;
  return setup;
}

// A health check with a 3 s budget: the slow clients of these tests would hold it for longer.
int health_status(int port) {
  httplib::Client c("127.0.0.1", port);
  c.set_connection_timeout(3, 0);
  c.set_read_timeout(3, 0);
  auto r = c.Get("/healthz");
  return r ? r->status : 0;
}

TEST(SlowClients, SlowlorisHeadersDoNotStarveHealthChecks) {
  InProcessServer server(small_server(4, 4));
  // Twice as many connections as threads, each adding one header line every 300 ms.
  Dribblers slow(server.port(), 8, "GET /healthz HTTP/1.1\r\nHost: a\r\n", "X-Slow: 1\r\n", 300ms);
  std::this_thread::sleep_for(500ms);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(health_status(server.port()), 200) << "check " << i;
}

TEST(SlowClients, HeadersHaveATotalDeadline) {
  ServerSetup setup = small_server(4, 4);
  setup.config.header_timeout_s = 1;
  InProcessServer server(setup);
  RawConnection c(server.port());
  ASSERT_TRUE(c.connected());
  c.send_text("GET /healthz HTTP/1.1\r\nHost: a\r\n");
  // Each line arrives well within the 10 s read timeout; the headers as a whole do not.
  EXPECT_TRUE(closed_while_dripping(c, "X-Slow: 1\r\n"));
}

TEST(SlowClients, SlowBodiesAreCutAtTheMinimumRate) {
  ServerSetup setup = small_server(4, 4);
  setup.config.read_timeout_s = 1;
  InProcessServer server(setup);
  RawConnection c(server.port());
  ASSERT_TRUE(c.connected());
  // 2000 bytes at 8 KiB/s take 0.25 s: the deadline is 1.25 s; one byte every 200 ms is slower.
  c.send_text(
      "POST /v1/captures HTTP/1.1\r\nHost: a\r\nContent-Type: image/jpeg\r\n"
      "Content-Length: 2000\r\n\r\n");
  EXPECT_TRUE(closed_while_dripping(c, "x"));
}

TEST(SlowClients, SlowBodiesYieldTheirThreads) {
  InProcessServer server(small_server(2, 2));
  Dribblers slow(server.port(), 4,
                 "POST /v1/captures HTTP/1.1\r\nHost: a\r\nContent-Type: image/jpeg\r\n"
                 "Content-Length: 100000\r\n\r\n",
                 "x", 300ms);
  std::this_thread::sleep_for(1500ms);  // past the age at which a body's rate is judged
  for (int i = 0; i < 3; ++i) EXPECT_EQ(health_status(server.port()), 200) << "check " << i;
}

TEST(SlowClients, IdleKeepAlivesYieldTheirThreads) {
  ServerSetup setup = small_server(2, 2);
  setup.config.keep_alive_timeout_s = 60;  // idle connections would hold both threads a minute
  InProcessServer server(setup);
  std::vector<std::unique_ptr<httplib::Client>> idle;
  for (int i = 0; i < 2; ++i) {
    idle.push_back(std::make_unique<httplib::Client>("127.0.0.1", server.port()));
    idle.back()->set_keep_alive(true);
    idle.back()->set_read_timeout(3, 0);
    auto r = idle.back()->Get("/healthz");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200);
  }
  for (int i = 0; i < 3; ++i) EXPECT_EQ(health_status(server.port()), 200) << "check " << i;
  // An evicted keep-alive client reconnects on its next request.
  auto again = idle[0]->Get("/healthz");
  ASSERT_TRUE(again);
  EXPECT_EQ(again->status, 200);
}

TEST(SlowClients, PipelinedRequestsAreAllAnswered) {
  InProcessServer server;
  const std::string get = "GET /healthz HTTP/1.1\r\nHost: a\r\n\r\n";
  RawResponse r = raw_request(server.port(), get + get +
                                                 "GET /healthz HTTP/1.1\r\nHost: a\r\n"
                                                 "Connection: close\r\n\r\n");
  size_t answers = 0;
  for (size_t at = r.text.find("HTTP/1.1 200"); at != std::string::npos;
       at = r.text.find("HTTP/1.1 200", at + 1))
    ++answers;
  EXPECT_EQ(answers, 3u) << r.text;
  EXPECT_TRUE(r.closed);
}

TEST(SlowClients, ConnectionsBeyondCapacityGetAFast503) {
  // One thread, no backlog; a body that has just started is not yet judged, so its thread
  // cannot be taken. With one allowed origin, a page there can read the refusal.
  ServerSetup setup = small_server(1, 0);
  setup.config.cors_origins = {"https://app.example"};
  InProcessServer server(setup);
  RawConnection busy(server.port());
  ASSERT_TRUE(busy.connected());
  busy.send_text(
      "POST /v1/captures HTTP/1.1\r\nHost: a\r\nContent-Type: image/jpeg\r\n"
      "Content-Length: 100000\r\n\r\nxx");
  std::this_thread::sleep_for(150ms);
  RawResponse r = raw_request(server.port(), "GET /healthz HTTP/1.1\r\nHost: a\r\n\r\n", 3s);
  EXPECT_EQ(r.status, 503) << r.text;
  EXPECT_NE(r.text.find("Retry-After: "), std::string::npos);
  EXPECT_NE(r.text.find("application/problem+json"), std::string::npos);
  EXPECT_NE(r.text.find("problem:overloaded\""), std::string::npos) << r.text;
  EXPECT_NE(r.text.find("Access-Control-Allow-Origin: https://app.example\r\n"), std::string::npos)
      << r.text;
  EXPECT_TRUE(r.closed);
}

TEST(SlowClients, EvictionPolicy) {
  using server::ConnectionPhase;
  using server::ConnectionView;
  server::ConnectionLimits limits;
  limits.min_body_rate = 1000;
  const auto now = server::SteadyClock::now();
  auto view = [&](size_t slot, ConnectionPhase phase, bool waiting, std::chrono::milliseconds age,
                  uint64_t bytes = 0) {
    return ConnectionView{slot, phase, waiting, now - age, bytes};
  };
  // Handling or sending: never.
  EXPECT_FALSE(server::choose_victim({view(0, ConnectionPhase::kRequest, false, 60s),
                                      view(1, ConnectionPhase::kHeaders, false, 60s)},
                                     now, limits));
  // Fresh headers and young or fast bodies: not yet.
  EXPECT_FALSE(server::choose_victim({view(0, ConnectionPhase::kHeaders, true, 50ms),
                                      view(1, ConnectionPhase::kRequest, true, 500ms, 0),
                                      view(2, ConnectionPhase::kRequest, true, 2s, 4000)},
                                     now, limits));
  // Idle first, then the oldest stalled header, then the slowest body.
  EXPECT_EQ(server::choose_victim({view(0, ConnectionPhase::kHeaders, true, 5s),
                                   view(1, ConnectionPhase::kIdle, true, 10ms),
                                   view(2, ConnectionPhase::kIdle, true, 20ms)},
                                  now, limits),
            2u);
  EXPECT_EQ(server::choose_victim({view(0, ConnectionPhase::kRequest, true, 5s, 10),
                                   view(1, ConnectionPhase::kHeaders, true, 200ms),
                                   view(2, ConnectionPhase::kHeaders, true, 300ms)},
                                  now, limits),
            2u);
  EXPECT_EQ(server::choose_victim({view(0, ConnectionPhase::kRequest, true, 5s, 4000),
                                   view(1, ConnectionPhase::kRequest, true, 5s, 10)},
                                  now, limits),
            1u);
}

}  // namespace
}  // namespace flashmat::test
