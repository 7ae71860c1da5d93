// Helpers for the service tests: temporary folders, synthetic photos, a real server on an
// ephemeral loopback port in this process (stopped and joined by its guard), the real
// flashmat-server and flashmat binaries as child processes (killed by their guard), raw socket
// requests for framing tests, and bounded waits. Header-only: tests/service globs *_test.cpp.
#pragma once

#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <mutex>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "flashmat/proto/api.h"
#include "flashmat/server/fake_engine.h"
#include "flashmat/server/service.h"
#include "store_backends.h"

extern char** environ;

namespace flashmat::test {

namespace fsys = std::filesystem;
using nlohmann::json;

class TempDir {
 public:
  TempDir() {
    std::string pattern = (fsys::temp_directory_path() / "flashmat-service-XXXXXX").string();
    if (!mkdtemp(pattern.data())) throw std::runtime_error("mkdtemp failed");
    path_ = pattern;
  }
  ~TempDir() {
    std::error_code ec;
    fsys::remove_all(path_, ec);
  }
  std::string operator/(const std::string& name) const { return (path_ / name).string(); }
  const fsys::path& path() const { return path_; }

 private:
  fsys::path path_;
};

// A synthetic "flash photo": a smooth gradient, a bright spot and seeded noise, so two seeds
// give different bytes (the server deduplicates identical uploads).
inline cv::Mat synthetic_image(int width, int height, int seed) {
  cv::Mat img(height, width, CV_8UC3);
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> noise(-12, 12);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      double dx = (x - width / 2.0) / width, dy = (y - height / 2.0) / height;
      double spot = 200.0 * std::exp(-(dx * dx + dy * dy) * 20.0);
      for (int c = 0; c < 3; ++c) {
        int v = static_cast<int>(40 + 30 * c + 60.0 * x / width + spot) + noise(rng);
        img.at<cv::Vec3b>(y, x)[c] = static_cast<uint8_t>(std::clamp(v, 0, 255));
      }
    }
  return img;
}

inline std::string encode(const cv::Mat& img, const std::string& ext) {
  std::vector<uint8_t> out;
  if (!cv::imencode(ext, img, out)) throw std::runtime_error("imencode failed");
  return std::string(out.begin(), out.end());
}

inline std::string jpeg_photo(int seed, int width = 640, int height = 480) {
  return encode(synthetic_image(width, height, seed), ".jpg");
}

inline std::string png_photo(int seed, int width = 400, int height = 300) {
  return encode(synthetic_image(width, height, seed), ".png");
}

// CRC-32 (IEEE), bit by bit: for hand-made PNG chunks and to check the server's ZIP CRCs.
inline uint32_t crc32_of(const std::string& data) {
  uint32_t crc = 0xffffffffu;
  for (unsigned char byte : data) {
    crc ^= byte;
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
  }
  return ~crc;
}

// A well-formed PNG header declaring width x height, with one tiny IDAT: what an attacker
// sends to make a decoder allocate gigabytes.
inline std::string png_declaring(uint32_t width, uint32_t height) {
  auto be32 = [](uint32_t v) {
    return std::string{char(v >> 24), char(v >> 16), char(v >> 8), char(v)};
  };
  auto chunk = [&](const std::string& type, const std::string& data) {
    return be32(uint32_t(data.size())) + type + data + be32(crc32_of(type + data));
  };
  std::string ihdr = be32(width) + be32(height) + std::string("\x08\x02\x00\x00\x00", 5);
  std::string idat("\x78\x9c\x63\x00\x00\x00\x01\x00\x01", 9);
  return std::string("\x89PNG\r\n\x1a\n", 8) + chunk("IHDR", ihdr) + chunk("IDAT", idat) +
         chunk("IEND", "");
}

inline cv::Mat decode(const std::string& bytes) {
  std::vector<uint8_t> v(bytes.begin(), bytes.end());
  return cv::imdecode(v, cv::IMREAD_UNCHANGED);
}

inline void write_file(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

inline std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// Polls `done` every 20 ms until it holds or `timeout` passes; returns whether it held.
inline bool wait_for(const std::function<bool()>& done,
                     std::chrono::milliseconds timeout = std::chrono::seconds(20)) {
  auto deadline = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return done();
}

inline json body_json(const httplib::Result& r) { return json::parse(r->body); }

inline std::string problem_slug(const httplib::Result& r) {
  return proto::problem_slug(json::parse(r->body).value("type", ""));
}

// ---- In-process server ---------------------------------------------------------------------

struct ServerSetup {
  std::string engine = "fake";
  int delay_ms = 0;
  server::ServiceConfig config;
};

// One slow worker behind a short queue: a few uploads fill it, for the backpressure tests.
inline ServerSetup slow_single_worker(int delay_ms, size_t queue_capacity) {
  ServerSetup setup;
  setup.engine = "fake-slow";
  setup.delay_ms = delay_ms;
  setup.config.workers = 1;
  setup.config.queue_capacity = queue_capacity;
  return setup;
}

// FLASHMAT_TEST_STORE=postgresql gives every in-process server that names no database a fresh
// PostgreSQL one (the `service_postgres` CTest entry: the API's tests on the second store).
inline std::unique_ptr<StoreBackend> test_store_backend() {
  const char* kind = std::getenv("FLASHMAT_TEST_STORE");
  if (!kind || std::string(kind) != "postgresql") return nullptr;
  auto backend = make_backend(StoreKind::kPostgres);
  if (!backend) throw std::runtime_error(skip_reason(StoreKind::kPostgres));
  return backend;
}

// A real Service on 127.0.0.1:<ephemeral> with a fake engine and a database in its own temp
// folder (or `db_path`, or see test_store_backend). The destructor stops, joins and drains it.
class InProcessServer {
 public:
  explicit InProcessServer(ServerSetup setup = {}, std::string db_path = "") {
    setup.config.host = "127.0.0.1";
    setup.config.port = 0;
    if (db_path.empty()) backend_ = test_store_backend();
    setup.config.db_path = !db_path.empty() ? db_path
                           : backend_       ? backend_->db()
                                            : dir_ / "captures.db";
    if (setup.config.workers == 0) setup.config.workers = 2;
    setup.config.drain_timeout_ms = 5000;
    db_path_ = setup.config.db_path;
    server::FakeEngineOptions fake;
    fake.name = setup.engine;
    fake.delay_ms = setup.delay_ms;
    fake.max_pixels = setup.config.max_pixels;
    service_ = std::make_unique<server::Service>(setup.config, server::make_fake_engine(fake),
                                                 [this](const json& e) {
                                                   std::lock_guard<std::mutex> lock(log_mutex_);
                                                   log_.push_back(e);
                                                 });
    port_ = service_->bind();
    thread_ = std::thread([this] { service_->serve(); });
    if (!service_->wait_until_serving(10000)) throw std::runtime_error("server did not start");
  }

  ~InProcessServer() {
    service_->stop();
    thread_.join();
    service_->drain();
  }

  int port() const { return port_; }
  std::string url() const { return "http://127.0.0.1:" + std::to_string(port_); }
  const std::string& db_path() const { return db_path_; }
  server::Service& service() { return *service_; }

  httplib::Client client(const std::string& api_key = "") const {
    httplib::Client c("127.0.0.1", port_);
    c.set_read_timeout(30, 0);
    c.set_write_timeout(30, 0);
    if (!api_key.empty()) c.set_bearer_token_auth(api_key);
    return c;
  }

  std::vector<json> log() const {
    std::lock_guard<std::mutex> lock(log_mutex_);
    return log_;
  }

 private:
  // Declared before the service: its log sink writes here until it is destroyed.
  TempDir dir_;
  std::unique_ptr<StoreBackend> backend_;  // the PostgreSQL database, when there is one
  mutable std::mutex log_mutex_;
  std::vector<json> log_;
  std::string db_path_;
  std::unique_ptr<server::Service> service_;
  std::thread thread_;
  int port_ = 0;
};

// Uploads raw bytes; returns the response.
inline httplib::Result upload(httplib::Client& c, const std::string& bytes,
                              const std::string& type = "image/jpeg", const std::string& query = "",
                              httplib::Headers headers = {}) {
  return c.Post((proto::captures_path() + query).c_str(), headers, bytes, type.c_str());
}

// Polls a capture until done or failed (bounded); returns its JSON.
// A JPEG upload with Transfer-Encoding: chunked (no Content-Length), in 4 KiB chunks.
inline httplib::Result chunked_upload(httplib::Client& c, const std::string& photo) {
  return c.Post(
      proto::captures_path().c_str(),
      [&](size_t offset, httplib::DataSink& sink) {
        if (offset < photo.size())
          sink.write(photo.data() + offset, std::min<size_t>(4096, photo.size() - offset));
        else
          sink.done();
        return true;
      },
      "image/jpeg");
}

inline json wait_capture(httplib::Client& c, const std::string& id,
                         std::chrono::seconds timeout = std::chrono::seconds(30)) {
  json last;
  wait_for(
      [&] {
        auto r = c.Get(proto::capture_path(id).c_str());
        if (!r || r->status != 200) return false;
        last = json::parse(r->body);
        return last["state"] == "done" || last["state"] == "failed";
      },
      timeout);
  return last;
}

// ---- Child processes -----------------------------------------------------------------------

inline std::string binary(const std::string& relative) {
  return std::string(FLASHMAT_BINARY_DIR) + "/" + relative;
}

// A child process with stdout and stderr in files; killed (SIGKILL) by the destructor if
// still running.
class Process {
 public:
  Process(const std::vector<std::string>& argv, const std::string& out_path,
          const std::string& err_path, const std::vector<std::string>& extra_env = {}) {
    if (!fsys::exists(argv.at(0))) throw std::runtime_error(argv[0] + " is not built");
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                     0644);
    posix_spawn_file_actions_addopen(&actions, 2, err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                     0644);
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    std::vector<std::string> env_storage;
    for (char** e = environ; *e; ++e) env_storage.emplace_back(*e);
    for (const auto& e : extra_env) env_storage.push_back(e);
    std::vector<char*> env;
    for (auto& e : env_storage) env.push_back(e.data());
    env.push_back(nullptr);
    int rc = posix_spawn(&pid_, args[0], &actions, nullptr, args.data(), env.data());
    posix_spawn_file_actions_destroy(&actions);
    if (rc != 0) throw std::runtime_error("posix_spawn failed for " + argv[0]);
  }
  ~Process() {
    if (running()) {
      kill(pid_, SIGKILL);
      wait(std::chrono::seconds(10));
    }
  }

  bool running() {
    if (exited_) return false;
    int status = 0;
    if (waitpid(pid_, &status, WNOHANG) == pid_) {
      exited_ = true;
      status_ = status;
      return false;
    }
    return true;
  }

  // Waits (bounded) for exit; the exit code, 128 + signal, or nullopt on timeout.
  std::optional<int> wait(std::chrono::milliseconds timeout) {
    if (!wait_for([&] { return !running(); }, timeout)) return std::nullopt;
    if (WIFEXITED(status_)) return WEXITSTATUS(status_);
    return 128 + WTERMSIG(status_);
  }

  void signal(int sig) { kill(pid_, sig); }
  pid_t pid() const { return pid_; }

 private:
  pid_t pid_ = -1;
  bool exited_ = false;
  int status_ = 0;
};

struct ProcessResult {
  int code = -1;
  std::string out, err;
};

// Runs a command to completion (bounded); code -1 on timeout.
inline ProcessResult run_process(const std::vector<std::string>& argv, const TempDir& dir,
                                 const std::vector<std::string>& extra_env = {},
                                 std::chrono::seconds timeout = std::chrono::seconds(60)) {
  static int counter = 0;
  std::string tag = std::to_string(++counter);
  std::string out = dir / ("run" + tag + ".out"), err = dir / ("run" + tag + ".err");
  ProcessResult r;
  {
    Process p(argv, out, err, extra_env);
    r.code = p.wait(timeout).value_or(-1);
  }
  r.out = read_file(out);
  r.err = read_file(err);
  return r;
}

// flashmat-server as a child: --port 0 --port-file, waits (bounded) for the port.
class ServerProcess {
 public:
  ServerProcess(const TempDir& dir, const std::string& db, std::vector<std::string> args,
                const std::string& name = "server") {
    port_file_ = dir / (name + ".port");
    err_path_ = dir / (name + ".err");
    std::error_code ec;
    fsys::remove(port_file_, ec);
    std::vector<std::string> argv = {
        binary("server/flashmat-server"), "--port", "0", "--port-file", port_file_, "--db", db};
    argv.insert(argv.end(), args.begin(), args.end());
    process_ = std::make_unique<Process>(argv, dir / (name + ".out"), err_path_);
    bool up = wait_for([&] { return fsys::exists(port_file_) || !process_->running(); },
                       std::chrono::seconds(60));
    if (!up || !fsys::exists(port_file_))
      throw std::runtime_error("flashmat-server did not start: " + read_file(err_path_));
    port_ = std::stoi(read_file(port_file_));
  }

  int port() const { return port_; }
  std::string url() const { return "http://127.0.0.1:" + std::to_string(port_); }
  Process& process() { return *process_; }
  std::string stderr_text() const { return read_file(err_path_); }
  httplib::Client client() const {
    httplib::Client c("127.0.0.1", port_);
    c.set_read_timeout(30, 0);
    return c;
  }

 private:
  std::string port_file_, err_path_;
  std::unique_ptr<Process> process_;
  int port_ = 0;
};

// ---- Raw sockets, for framing the HTTP client would not send -------------------------------

struct RawResponse {
  int status = 0;
  std::string text;     // everything read
  bool closed = false;  // the server closed the connection after answering
};

// Sends `request` and reads until the server closes or `timeout` passes.
inline RawResponse raw_request(int port, const std::string& request,
                               std::chrono::milliseconds timeout = std::chrono::seconds(5)) {
  RawResponse r;
  int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0) {
    close(fd);
    return r;
  }
  timeval tv{0, 100 * 1000};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  send(fd, request.data(), request.size(), MSG_NOSIGNAL);
  auto deadline = std::chrono::steady_clock::now() + timeout;
  char buf[4096];
  while (std::chrono::steady_clock::now() < deadline) {
    ssize_t n = recv(fd, buf, sizeof buf, 0);
    if (n == 0) {
      r.closed = true;
      break;
    }
    if (n > 0) r.text.append(buf, static_cast<size_t>(n));
    if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK) {
      r.closed = true;  // reset
      break;
    }
  }
  close(fd);
  if (r.text.rfind("HTTP/1.1 ", 0) == 0) r.status = std::atoi(r.text.c_str() + 9);
  return r;
}

}  // namespace flashmat::test
