#include "flashmat/client/progress_bar.h"

#include <unistd.h>

#include <cstdio>

namespace flashmat::client {

ProgressBar::ProgressBar(int64_t total, std::ostream& out, std::string label, int interactive)
    : total_(total),
      out_(out),
      label_(std::move(label)),
      interactive_(interactive < 0 ? isatty(STDERR_FILENO) != 0 : interactive == 1),
      start_(Clock::now()),
      last_draw_(start_) {}

std::string ProgressBar::format_duration(double seconds) {
  if (seconds < 0 || seconds != seconds) return "?";
  auto s = static_cast<int64_t>(seconds + 0.5);
  char buf[32];
  if (s < 60)
    std::snprintf(buf, sizeof buf, "%llds", static_cast<long long>(s));
  else if (s < 3600)
    std::snprintf(buf, sizeof buf, "%lldm%02llds", static_cast<long long>(s / 60),
                  static_cast<long long>(s % 60));
  else
    std::snprintf(buf, sizeof buf, "%lldh%02lldm", static_cast<long long>(s / 3600),
                  static_cast<long long>(s / 60 % 60));
  return buf;
}

std::string ProgressBar::line_locked() const {
  constexpr int kWidth = 24;
  double elapsed = std::chrono::duration<double>(Clock::now() - start_).count();
  double frac = total_ > 0 ? double(done_) / double(total_) : 0.0;
  int filled = static_cast<int>(frac * kWidth);
  std::string bar(filled, '#');
  bar.resize(kWidth, '.');
  double rate = elapsed > 0 ? done_ / elapsed : 0.0;
  double eta = rate > 0 ? (total_ - done_) / rate : -1;
  char buf[160];
  std::snprintf(
      buf, sizeof buf, "%s [%s] %lld/%lld %3.0f%%  %lld failed  %.2f/s  elapsed %s  eta %s",
      label_.c_str(), bar.c_str(), static_cast<long long>(done_), static_cast<long long>(total_),
      frac * 100, static_cast<long long>(failed_), rate, format_duration(elapsed).c_str(),
      done_ >= total_ ? "0s" : format_duration(eta).c_str());
  return buf;
}

std::string ProgressBar::line() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return line_locked();
}

void ProgressBar::draw_locked(bool final) {
  if (interactive_) {
    auto now = Clock::now();
    if (!final && now - last_draw_ < std::chrono::milliseconds(200)) return;
    last_draw_ = now;
    out_ << "\r" << line_locked() << "\x1b[K" << (final ? "\n" : "") << std::flush;
    return;
  }
  int decile = total_ > 0 ? static_cast<int>(10 * done_ / total_) : 0;
  if (final || decile != last_decile_) {
    last_decile_ = decile;
    out_ << line_locked() << "\n" << std::flush;
  }
}

void ProgressBar::advance(bool failed) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++done_;
  if (failed) ++failed_;
  draw_locked(false);
}

void ProgressBar::finish() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (finished_) return;
  finished_ = true;
  draw_locked(true);
}

}  // namespace flashmat::client
