#include "flashmat/client/loadtest.h"

#include <httplib.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <iterator>
#include <mutex>
#include <optional>
#include <random>
#include <stdexcept>
#include <thread>

namespace flashmat::client {
namespace {

using Clock = std::chrono::steady_clock;

enum class Kind { kGet, kUpload, kCapture };

struct Route {
  std::string name;  // as reported
  Kind kind;
  std::string path;  // for kGet
};

constexpr const char* kCaptureRoute = "capture end-to-end";
// How often the capture route polls: the resolution of its end-to-end time.
constexpr auto kPollInterval = std::chrono::milliseconds(100);

struct Sample {
  const Route* route;
  int status;
  double ms;
};

std::vector<Route> pick_routes(const LoadtestOptions& o, bool have_photo) {
  std::vector<std::string> names = o.routes;
  if (names.empty()) {
    names = {"health", "list"};
    if (!o.capture_id.empty()) names.insert(names.end(), {"status", "map"});
    if (have_photo) names.push_back("upload");
  }
  auto need = [](bool have, const std::string& route, const char* what) {
    if (!have) throw std::invalid_argument("route '" + route + "' needs " + what);
  };
  std::vector<Route> routes;
  for (const auto& n : names) {
    if (n == "health") {
      routes.push_back({"GET /healthz", Kind::kGet, proto::health_path()});
    } else if (n == "list") {
      routes.push_back({"GET /v1/captures", Kind::kGet, "/v1/captures?limit=10"});
    } else if (n == "status") {
      need(!o.capture_id.empty(), n, "--capture ID");
      routes.push_back({"GET /v1/captures/{id}", Kind::kGet, proto::capture_path(o.capture_id)});
    } else if (n == "map") {
      need(!o.capture_id.empty(), n, "--capture ID");
      routes.push_back({"GET /v1/captures/{id}/maps/{map}.png", Kind::kGet,
                        proto::map_path(o.capture_id, "normal")});
    } else if (n == "upload") {
      need(have_photo, n, "--photo FILE");
      routes.push_back({"POST /v1/captures", Kind::kUpload, ""});
    } else if (n == "capture") {
      need(have_photo, n, "--photo FILE");
      routes.push_back({kCaptureRoute, Kind::kCapture, ""});
    } else {
      throw std::invalid_argument("unknown route '" + n +
                                  "'; routes are health, list, status, map, upload, capture");
    }
  }
  return routes;
}

}  // namespace

double percentile(const std::vector<double>& sorted, double p) {
  if (sorted.empty()) return 0;
  size_t rank = static_cast<size_t>(std::ceil(p / 100.0 * sorted.size()));
  return sorted[std::min(sorted.size() - 1, rank == 0 ? 0 : rank - 1)];
}

std::vector<uint8_t> with_jpeg_comment(const std::vector<uint8_t>& jpeg, const std::string& text) {
  if (jpeg.size() < 2 || jpeg[0] != 0xFF || jpeg[1] != 0xD8)
    throw std::invalid_argument("not a JPEG (no start-of-image marker)");
  const size_t size = std::min<size_t>(text.size(), 65533);
  const size_t length = size + 2;  // a segment's length counts its two length bytes
  const uint8_t header[] = {0xFF,
                            0xD8,
                            0xFF,
                            0xFE,
                            static_cast<uint8_t>(length >> 8),
                            static_cast<uint8_t>(length & 0xFF)};
  std::vector<uint8_t> out(sizeof header + size + jpeg.size() - 2);
  auto at = std::copy(std::begin(header), std::end(header), out.begin());  // SOI, then COM
  at = std::copy(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(size), at);
  std::copy(jpeg.begin() + 2, jpeg.end(), at);
  return out;
}

namespace {

// What the worker threads share: the photo, the run's clock and counters.
struct LoadRun {
  std::vector<uint8_t> photo;
  std::string photo_type;
  bool unique_uploads = false;
  std::string run_tag;  // distinct across runs, so a second run is not deduplicated
  Clock::time_point start, deadline;
  std::atomic<int64_t> issued{0};
  std::atomic<int64_t> unfinished{0};
};

// One worker's connection and its requests.
class LoadClient {
 public:
  LoadClient(const ClientConfig& config, const LoadRun& run) : run_(run), http_(config.url) {
    http_.set_connection_timeout(config.connect_timeout_s, 0);
    http_.set_read_timeout(config.timeout_s, 0);
    http_.set_keep_alive(true);
    http_.set_tcp_nodelay(true);
    if (!config.api_key.empty()) http_.set_bearer_token_auth(config.api_key);
  }

  // Request i on its route: the status (0: no answer), or nullopt for a capture the deadline
  // cut short.
  std::optional<int> request(const Route& route, int64_t i) {
    if (route.kind == Kind::kCapture) return capture(i);
    httplib::Result r = route.kind == Kind::kUpload ? post(i) : http_.Get(route.path.c_str());
    return r ? r->status : 0;
  }

 private:
  httplib::Result post(int64_t i) {
    std::vector<uint8_t> tagged;
    if (run_.unique_uploads)
      tagged = with_jpeg_comment(run_.photo, run_.run_tag + std::to_string(i));
    const std::vector<uint8_t>& body = run_.unique_uploads ? tagged : run_.photo;
    return http_.Post(proto::captures_path().c_str(), reinterpret_cast<const char*>(body.data()),
                      body.size(), run_.photo_type.c_str());
  }

  // Upload, then poll until done (200) or failed (its problem's status); nullopt when the
  // deadline comes first.
  std::optional<int> capture(int64_t i) {
    httplib::Result r = post(i);
    if (!r || (r->status != 200 && r->status != 202)) return r ? r->status : 0;
    try {
      auto c = nlohmann::json::parse(r->body).get<proto::CaptureResource>();
      const std::string path = proto::capture_path(c.id);
      for (;;) {
        if (c.state == proto::CaptureState::kDone) return 200;
        if (c.state == proto::CaptureState::kFailed) return c.error ? c.error->status : 500;
        auto now = Clock::now();
        if (now >= run_.deadline) return std::nullopt;
        std::this_thread::sleep_for(std::min<Clock::duration>(kPollInterval, run_.deadline - now));
        r = http_.Get(path.c_str());
        if (!r || r->status != 200) return r ? r->status : 0;
        c = nlohmann::json::parse(r->body).get<proto::CaptureResource>();
      }
    } catch (const nlohmann::json::exception&) {
      return 0;  // not a capture: counted like a broken response
    }
  }

  const LoadRun& run_;
  httplib::Client http_;
};

LoadtestReport summarize(const std::vector<Sample>& samples, double elapsed_s,
                         int64_t unfinished) {
  LoadtestReport report;
  report.elapsed_s = elapsed_s;
  std::map<std::string, std::vector<double>> latencies;
  for (const auto& s : samples) {
    RouteStats& rs = report.routes[s.route->name];
    ++rs.count;
    ++rs.statuses[s.status];
    if (s.status == 0 || s.status >= 400) {
      ++rs.errors;
      ++report.errors;
    } else if (s.route->kind == Kind::kCapture) {
      ++report.captures_done;
    }
    latencies[s.route->name].push_back(s.ms);
  }
  for (auto& [route, values] : latencies) {
    std::sort(values.begin(), values.end());
    RouteStats& rs = report.routes[route];
    rs.p50_ms = percentile(values, 50);
    rs.p95_ms = percentile(values, 95);
    rs.p99_ms = percentile(values, 99);
    rs.max_ms = values.back();
  }
  report.requests = static_cast<int64_t>(samples.size());
  report.throughput = report.elapsed_s > 0 ? report.requests / report.elapsed_s : 0;
  report.captures_unfinished = unfinished;
  report.captures_per_minute =
      report.elapsed_s > 0 ? 60.0 * static_cast<double>(report.captures_done) / report.elapsed_s
                           : 0;
  return report;
}

}  // namespace

LoadtestReport run_loadtest(const ClientConfig& config, const LoadtestOptions& o) {
  LoadRun run;
  if (!o.photo_path.empty()) run.photo = read_file(o.photo_path);
  run.photo_type = sniff_content_type(run.photo);
  const std::vector<Route> routes = pick_routes(o, !run.photo.empty());
  run.unique_uploads = o.unique || std::any_of(routes.begin(), routes.end(), [](const Route& r) {
                         return r.kind == Kind::kCapture;
                       });
  if (run.unique_uploads && !run.photo.empty() && run.photo_type != "image/jpeg")
    throw std::invalid_argument("unique uploads and the capture route need a JPEG photo");
  ApiClient(config).ready();  // fails fast, with a clear line, when nothing listens there
  run.run_tag = "flashmat loadtest " + std::to_string(std::random_device{}()) + " ";
  run.start = Clock::now();
  run.deadline = run.start + std::chrono::duration_cast<Clock::duration>(
                                 std::chrono::duration<double>(o.duration_s));

  std::mutex mutex;  // guards samples
  std::vector<Sample> samples;
  auto worker = [&] {
    LoadClient client(config, run);
    std::vector<Sample> local;
    for (;;) {
      const int64_t i = run.issued++;
      if (i >= o.max_requests) break;
      if (o.rate > 0) {
        auto slot = run.start + std::chrono::duration_cast<Clock::duration>(
                                    std::chrono::duration<double>(double(i) / o.rate));
        if (slot >= run.deadline) break;
        std::this_thread::sleep_until(slot);
      }
      if (Clock::now() >= run.deadline) break;
      const Route& route = routes[static_cast<size_t>(i) % routes.size()];
      const auto t0 = Clock::now();
      const std::optional<int> status = client.request(route, i);
      if (!status) {
        ++run.unfinished;
        continue;
      }
      local.push_back(
          {&route, *status, std::chrono::duration<double, std::milli>(Clock::now() - t0).count()});
    }
    std::lock_guard<std::mutex> lock(mutex);
    samples.insert(samples.end(), local.begin(), local.end());
  };
  std::vector<std::thread> threads;
  for (int t = 0; t < std::max(1, o.concurrency); ++t) threads.emplace_back(worker);
  for (auto& t : threads) t.join();
  return summarize(samples, std::chrono::duration<double>(Clock::now() - run.start).count(),
                   run.unfinished.load());
}

void print_loadtest(const LoadtestReport& r, std::ostream& out) {
  char buf[256];
  std::snprintf(buf, sizeof buf, "%lld requests in %.2f s: %.1f req/s, %lld errors\n",
                static_cast<long long>(r.requests), r.elapsed_s, r.throughput,
                static_cast<long long>(r.errors));
  out << buf;
  std::snprintf(buf, sizeof buf, "%-42s %8s %8s %9s %9s %9s %9s  %s\n", "route", "count", "errors",
                "p50 ms", "p95 ms", "p99 ms", "max ms", "statuses");
  out << buf;
  for (const auto& [route, s] : r.routes) {
    std::string statuses;
    for (const auto& [status, n] : s.statuses)
      statuses += (statuses.empty() ? "" : " ") +
                  (status == 0 ? std::string("net") : std::to_string(status)) + ":" +
                  std::to_string(n);
    std::snprintf(buf, sizeof buf, "%-42s %8lld %8lld %9.2f %9.2f %9.2f %9.2f  %s\n", route.c_str(),
                  static_cast<long long>(s.count), static_cast<long long>(s.errors), s.p50_ms,
                  s.p95_ms, s.p99_ms, s.max_ms, statuses.c_str());
    out << buf;
  }
  if (r.routes.count(kCaptureRoute) || r.captures_unfinished > 0) {
    std::snprintf(buf, sizeof buf,
                  "captures: %lld done, %.1f per minute; %lld unfinished at the deadline\n",
                  static_cast<long long>(r.captures_done), r.captures_per_minute,
                  static_cast<long long>(r.captures_unfinished));
    out << buf;
  }
}

}  // namespace flashmat::client
