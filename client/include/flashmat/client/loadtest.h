// `flashmat loadtest`: C concurrent clients for S seconds (and at most N requests), optionally
// paced to R requests per second overall, against a mix of routes, each request taking the next
// one round robin:
//   health   GET /healthz
//   list     GET /v1/captures?limit=10
//   status   GET /v1/captures/{id}                  (--capture ID)
//   map      GET /v1/captures/{id}/maps/normal.png  (--capture ID)
//   upload   POST /v1/captures                      (--photo FILE); repeats of one photo are
//            deduplicated by the server, so this measures the accept path, not inference,
//            unless --unique makes every upload a new capture
//   capture  upload a new capture and poll it until done or failed: end-to-end time, and
//            captures per minute (--photo FILE; a capture unfinished at the deadline is counted
//            apart, not as a request)
// By default the mix is health and list, plus status and map with --capture, plus upload with
// --photo; --routes picks others. Reports throughput and p50/p95/p99 latency per route, and
// errors by status.
#pragma once

#include <cstdint>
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
  std::string photo_path;           // for upload and capture
  std::string capture_id;           // for status and map
  std::vector<std::string> routes;  // names above; empty: the default mix
  // Each upload carries its own JPEG comment (a COM segment: same pixels, other bytes), so the
  // server queues it as a new capture. The capture route always does this.
  bool unique = false;
};

struct RouteStats {
  int64_t count = 0;
  int64_t errors = 0;               // network failures and statuses >= 400
  std::map<int, int64_t> statuses;  // 0 = network failure; capture: 200 done, else its problem
  double p50_ms = 0, p95_ms = 0, p99_ms = 0, max_ms = 0;
};

struct LoadtestReport {
  double elapsed_s = 0;
  int64_t requests = 0;
  int64_t errors = 0;
  double throughput = 0;  // requests per second
  std::map<std::string, RouteStats> routes;
  // The capture route: captures done within the run, per minute of it, and those still queued
  // or running at the deadline.
  int64_t captures_done = 0;
  double captures_per_minute = 0;
  int64_t captures_unfinished = 0;
};

// Throws std::invalid_argument for an unknown route name, status or map without capture_id,
// upload or capture without photo_path, or a unique upload of a photo that is not a JPEG; then
// ClientError when the server is not ready (GET /readyz), before any load.
LoadtestReport run_loadtest(const ClientConfig& config, const LoadtestOptions& options);
void print_loadtest(const LoadtestReport& report, std::ostream& out);

// Nearest-rank percentile of sorted values (p in [0,100]); 0 for none.
double percentile(const std::vector<double>& sorted, double p);

// `jpeg` with a comment segment after its start-of-image marker: other bytes, same pixels.
std::vector<uint8_t> with_jpeg_comment(const std::vector<uint8_t>& jpeg, const std::string& text);

}  // namespace flashmat::client
