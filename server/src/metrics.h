// Prometheus metrics of the service, rendered in the text exposition format (0.0.4).
//   flashmat_http_requests_total{route,method,status}       counter
//   flashmat_http_request_duration_seconds{route,method}    histogram
//   flashmat_capture_stage_duration_seconds{stage}          histogram (inference, total, ...)
//   flashmat_jobs_total{outcome}                            counter (done, failed, requeued)
// plus the gauges the caller passes to `render` (queue depth, captures by state, ...).
//
// Thread safety: safe for concurrent use; one mutex guards all series.
#pragma once

#include <map>
#include <mutex>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

namespace flashmat::server {

struct Histogram {
  std::vector<double> bounds;    // upper bounds, seconds
  std::vector<uint64_t> counts;  // per bucket (not cumulative); counts.size() == bounds.size()+1
  double sum = 0;
  uint64_t count = 0;
  void observe(double value);
};

struct Gauge {
  std::string name, help;
  std::vector<std::pair<std::string, double>> samples;  // label text ("" or `state="done"`)
};

class Metrics {
 public:
  void observe_request(const std::string& route, const std::string& method, int status,
                       double seconds);
  void observe_stage(const std::string& stage, double seconds);
  void count_job(const std::string& outcome);

  std::string render(const std::vector<Gauge>& gauges) const;

 private:
  mutable std::mutex mutex_;
  std::map<std::tuple<std::string, std::string, int>, uint64_t> requests_;
  std::map<std::pair<std::string, std::string>, Histogram> latency_;
  std::map<std::string, Histogram> stages_;
  std::map<std::string, uint64_t> jobs_;
};

}  // namespace flashmat::server
