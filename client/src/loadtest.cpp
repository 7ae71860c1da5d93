#include "flashmat/client/loadtest.h"

#include <httplib.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <thread>

namespace flashmat::client {
namespace {

using Clock = std::chrono::steady_clock;

struct Sample {
  std::string route;
  int status;
  double ms;
};

}  // namespace

double percentile(const std::vector<double>& sorted, double p) {
  if (sorted.empty()) return 0;
  size_t rank = static_cast<size_t>(std::ceil(p / 100.0 * sorted.size()));
  return sorted[std::min(sorted.size() - 1, rank == 0 ? 0 : rank - 1)];
}

LoadtestReport run_loadtest(const ClientConfig& config, const LoadtestOptions& o) {
  std::vector<uint8_t> photo;
  if (!o.photo_path.empty()) photo = read_file(o.photo_path);
  std::string photo_type = sniff_content_type(photo);

  // The mix: each request takes the next entry, round robin.
  std::vector<std::pair<std::string, std::string>> mix = {
      {"GET /healthz", "/healthz"}, {"GET /v1/captures", "/v1/captures?limit=10"}};
  if (!o.capture_id.empty()) {
    mix.push_back({"GET /v1/captures/{id}", proto::capture_path(o.capture_id)});
    mix.push_back(
        {"GET /v1/captures/{id}/maps/{map}.png", proto::map_path(o.capture_id, "normal")});
  }
  if (!photo.empty()) mix.push_back({"POST /v1/captures", ""});

  std::atomic<int64_t> issued{0};
  std::mutex mutex;  // guards samples
  std::vector<Sample> samples;
  auto start = Clock::now();
  auto deadline = start + std::chrono::duration_cast<Clock::duration>(
                              std::chrono::duration<double>(o.duration_s));

  auto worker = [&] {
    httplib::Client http(config.url);
    http.set_connection_timeout(config.connect_timeout_s, 0);
    http.set_read_timeout(config.timeout_s, 0);
    http.set_keep_alive(true);
    http.set_tcp_nodelay(true);
    if (!config.api_key.empty()) http.set_bearer_token_auth(config.api_key);
    std::vector<Sample> local;
    for (;;) {
      int64_t i = issued++;
      if (i >= o.max_requests) break;
      if (o.rate > 0) {
        auto slot = start + std::chrono::duration_cast<Clock::duration>(
                                std::chrono::duration<double>(double(i) / o.rate));
        if (slot >= deadline) break;
        std::this_thread::sleep_until(slot);
      }
      if (Clock::now() >= deadline) break;
      const auto& [route, path] = mix[static_cast<size_t>(i) % mix.size()];
      auto t0 = Clock::now();
      httplib::Result r = path.empty() ? http.Post(proto::captures_path().c_str(),
                                                   reinterpret_cast<const char*>(photo.data()),
                                                   photo.size(), photo_type.c_str())
                                       : http.Get(path.c_str());
      double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
      local.push_back({route, r ? r->status : 0, ms});
    }
    std::lock_guard<std::mutex> lock(mutex);
    samples.insert(samples.end(), local.begin(), local.end());
  };
  std::vector<std::thread> threads;
  for (int t = 0; t < std::max(1, o.concurrency); ++t) threads.emplace_back(worker);
  for (auto& t : threads) t.join();

  LoadtestReport report;
  report.elapsed_s = std::chrono::duration<double>(Clock::now() - start).count();
  std::map<std::string, std::vector<double>> latencies;
  for (const auto& s : samples) {
    RouteStats& rs = report.routes[s.route];
    ++rs.count;
    ++rs.statuses[s.status];
    if (s.status == 0 || s.status >= 400) {
      ++rs.errors;
      ++report.errors;
    }
    latencies[s.route].push_back(s.ms);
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
  return report;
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
}

}  // namespace flashmat::client
