#include "metrics.h"

#include <algorithm>
#include <cstdio>
#include <sstream>

namespace flashmat::server {
namespace {

const std::vector<double>& request_bounds() {
  static const std::vector<double> b = {0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1,
                                        0.25,  0.5,    1,     2.5,  5,     10};
  return b;
}

const std::vector<double>& stage_bounds() {
  static const std::vector<double> b = {0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1, 2, 4, 8, 16, 32, 64};
  return b;
}

Histogram make_histogram(const std::vector<double>& bounds) {
  Histogram h;
  h.bounds = bounds;
  h.counts.assign(bounds.size() + 1, 0);
  return h;
}

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.10g", v);
  return buf;
}

// Label values are ours (route templates, states), but escape anyway.
std::string escape(const std::string& v) {
  std::string out;
  for (char c : v) {
    if (c == '\\' || c == '"') out += '\\';
    if (c == '\n') {
      out += "\\n";
      continue;
    }
    out += c;
  }
  return out;
}

void write_histogram(std::ostringstream& os, const std::string& name, const std::string& labels,
                     const Histogram& h) {
  std::string sep = labels.empty() ? "" : ",";
  uint64_t cumulative = 0;
  for (size_t i = 0; i < h.bounds.size(); ++i) {
    cumulative += h.counts[i];
    os << name << "_bucket{" << labels << sep << "le=\"" << num(h.bounds[i]) << "\"} " << cumulative
       << "\n";
  }
  cumulative += h.counts.back();
  os << name << "_bucket{" << labels << sep << "le=\"+Inf\"} " << cumulative << "\n";
  std::string braces = labels.empty() ? "" : "{" + labels + "}";
  os << name << "_sum" << braces << " " << num(h.sum) << "\n";
  os << name << "_count" << braces << " " << h.count << "\n";
}

}  // namespace

void Histogram::observe(double value) {
  size_t i = std::lower_bound(bounds.begin(), bounds.end(), value) - bounds.begin();
  ++counts[i];
  sum += value;
  ++count;
}

void Metrics::observe_request(const std::string& route, const std::string& method, int status,
                              double seconds) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++requests_[{route, method, status}];
  auto key = std::make_pair(route, method);
  auto it = latency_.find(key);
  if (it == latency_.end()) it = latency_.emplace(key, make_histogram(request_bounds())).first;
  it->second.observe(seconds);
}

void Metrics::observe_stage(const std::string& stage, double seconds) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = stages_.find(stage);
  if (it == stages_.end()) it = stages_.emplace(stage, make_histogram(stage_bounds())).first;
  it->second.observe(seconds);
}

void Metrics::count_job(const std::string& outcome) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++jobs_[outcome];
}

std::string Metrics::render(const std::vector<Gauge>& gauges) const {
  std::ostringstream os;
  std::lock_guard<std::mutex> lock(mutex_);
  os << "# HELP flashmat_http_requests_total HTTP requests by route template, method and status.\n"
     << "# TYPE flashmat_http_requests_total counter\n";
  for (const auto& [key, n] : requests_) {
    const auto& [route, method, status] = key;
    os << "flashmat_http_requests_total{route=\"" << escape(route) << "\",method=\"" << method
       << "\",status=\"" << status << "\"} " << n << "\n";
  }
  os << "# HELP flashmat_http_request_duration_seconds Time from request headers to response.\n"
     << "# TYPE flashmat_http_request_duration_seconds histogram\n";
  for (const auto& [key, h] : latency_)
    write_histogram(os, "flashmat_http_request_duration_seconds",
                    "route=\"" + escape(key.first) + "\",method=\"" + key.second + "\"", h);
  os << "# HELP flashmat_capture_stage_duration_seconds Time per capture stage (inference is "
        "the network's forward pass).\n"
     << "# TYPE flashmat_capture_stage_duration_seconds histogram\n";
  for (const auto& [stage, h] : stages_)
    write_histogram(os, "flashmat_capture_stage_duration_seconds",
                    "stage=\"" + escape(stage) + "\"", h);
  os << "# HELP flashmat_jobs_total Capture jobs finished by a worker, by outcome.\n"
     << "# TYPE flashmat_jobs_total counter\n";
  for (const char* outcome : {"done", "failed", "requeued"}) {
    auto it = jobs_.find(outcome);
    os << "flashmat_jobs_total{outcome=\"" << outcome << "\"} "
       << (it == jobs_.end() ? 0 : it->second) << "\n";
  }
  for (const auto& g : gauges) {
    os << "# HELP " << g.name << " " << g.help << "\n# TYPE " << g.name << " gauge\n";
    for (const auto& [labels, v] : g.samples)
      os << g.name << (labels.empty() ? "" : "{" + labels + "}") << " " << num(v) << "\n";
  }
  return os.str();
}

}  // namespace flashmat::server
