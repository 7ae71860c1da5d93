// Progress bar; see progress.h.
#include "flashmat/base/progress.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>

namespace flashmat {

ProgressBar::ProgressBar(int64_t total, std::ostream& out, Options options)
    : total_(total),
      out_(out),
      options_(std::move(options)),
      start_(Clock::now()),
      last_draw_(start_ - std::chrono::seconds(1)) {
  interactive_ = options_.interactive >= 0 ? options_.interactive == 1
                                           : (&out_ == &std::cerr && isatty(STDERR_FILENO)) ||
                                                 (&out_ == &std::cout && isatty(STDOUT_FILENO));
}

ProgressBar::ProgressBar(int64_t total, std::ostream& out) : ProgressBar(total, out, Options{}) {}

ProgressBar::~ProgressBar() {
  if (!finished_) finish();
}

double ProgressBar::elapsed_seconds() const {
  return std::chrono::duration<double>(Clock::now() - start_).count();
}

std::string ProgressBar::format_duration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  const int64_t s = int64_t(std::llround(seconds));
  char buf[32];
  if (s < 60) {
    std::snprintf(buf, sizeof buf, "%llds", static_cast<long long>(s));
  } else if (s < 3600) {
    std::snprintf(buf, sizeof buf, "%lldm%02llds", static_cast<long long>(s / 60),
                  static_cast<long long>(s % 60));
  } else {
    std::snprintf(buf, sizeof buf, "%lldh%02lldm", static_cast<long long>(s / 3600),
                  static_cast<long long>((s % 3600) / 60));
  }
  return buf;
}

std::string ProgressBar::line() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return line_locked();
}

int64_t ProgressBar::done() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return done_;
}

std::string ProgressBar::line_locked() const {
  const double t = elapsed_seconds();
  const double rate = t > 0 ? double(done_) / t : 0.0;
  std::string text = options_.label.empty() ? "" : options_.label + " ";
  char buf[96];
  if (total_ > 0) {
    const double frac = std::clamp(double(done_) / double(total_), 0.0, 1.0);
    const int filled = int(frac * options_.width);
    text += "[" + std::string(filled, '#') + std::string(options_.width - filled, '.') + "] ";
    std::snprintf(buf, sizeof buf, "%lld/%lld %s (%3.0f%%) %.1f %s/s",
                  static_cast<long long>(done_), static_cast<long long>(total_),
                  options_.unit.c_str(), frac * 100.0, rate, options_.unit.c_str());
    text += buf;
    if (options_.count_failures) text += ", " + std::to_string(failed_) + " failed";
    if (finished_) {
      text += " in " + format_duration(t);
    } else {
      const double eta = rate > 0 ? double(total_ - done_) / rate : -1;
      text += " ETA " + format_duration(eta);
    }
  } else {
    std::snprintf(buf, sizeof buf, "%lld %s %.1f %s/s", static_cast<long long>(done_),
                  options_.unit.c_str(), rate, options_.unit.c_str());
    text += buf;
    if (options_.count_failures) text += ", " + std::to_string(failed_) + " failed";
    if (finished_) text += " in " + format_duration(t);
  }
  return text;
}

void ProgressBar::add(int64_t n, int64_t failed) {
  std::lock_guard<std::mutex> lock(mutex_);
  done_ += n;
  failed_ += failed;
  draw_locked(false);
}

void ProgressBar::update(int64_t done) {
  std::lock_guard<std::mutex> lock(mutex_);
  done_ = done;
  draw_locked(false);
}

void ProgressBar::finish() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (finished_) return;
  finished_ = true;
  draw_locked(true);
}

void ProgressBar::draw_locked(bool final) {
  const Clock::time_point now = Clock::now();
  if (interactive_) {
    if (!final && now - last_draw_ < std::chrono::milliseconds(100)) return;
    last_draw_ = now;
    out_ << '\r' << line_locked() << "\x1b[K" << (final ? "\n" : "") << std::flush;
    return;
  }
  // Plain mode: one line per 10 % (or per 10 s when the total is unknown) and a final line.
  const int decile = total_ > 0 ? int(10 * std::min(done_, total_) / total_)
                                : int(std::chrono::duration<double>(now - start_).count() / 10);
  if (!final && total_ > 0 && decile >= 10) return;  // the final line reports completion
  if (final || decile != last_decile_) {
    last_decile_ = decile;
    out_ << line_locked() << '\n' << std::flush;
  }
}

}  // namespace flashmat
