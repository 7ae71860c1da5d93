// `flashmat loadtest`: C concurrent clients for S seconds (and at most N requests), optionally
// paced to R requests per second overall, against a mix of routes: health, list, and, when
// given, a capture's resource and map (--capture) and uploads of a photo (--photo; repeats are
// deduplicated by the server, so this measures the accept path, not inference). Reports
// throughput and p50/p95/p99 latency per route, and errors by status.
#pragma once

#include <map>
#include <ostream>
#include <string>
#include <vector>

#include "flashmat/client/api_client.h"

namespace flashmat::client {

struct LoadtestOptions {
  int concurrency = 4;
  double duration_s = 10;
  double rate = 0;  // requests per second overall; 0: as fast as possible
  int64_t max_requests = 100000;
  std::string photo_path;  // adds POST /v1/captures
  std::string capture_id;  // adds GET /v1/captures/{id} and a map
};

struct RouteStats {
  int64_t count = 0;
  int64_t errors = 0;               // network failures and statuses >= 400
  std::map<int, int64_t> statuses;  // 0 = network failure
  double p50_ms = 0, p95_ms = 0, p99_ms = 0, max_ms = 0;
};

struct LoadtestReport {
  double elapsed_s = 0;
  int64_t requests = 0;
  int64_t errors = 0;
  double throughput = 0;  // requests per second
  std::map<std::string, RouteStats> routes;
};

LoadtestReport run_loadtest(const ClientConfig& config, const LoadtestOptions& options);
void print_loadtest(const LoadtestReport& report, std::ostream& out);

// Nearest-rank percentile of sorted values (p in [0,100]); 0 for none.
double percentile(const std::vector<double>& sorted, double p);

}  // namespace flashmat::client
