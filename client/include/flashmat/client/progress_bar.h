// A progress line for the client's long commands (batch): done/total, failures, rate and ETA.
// Redrawn in place on a terminal (at most every 200 ms), otherwise printed every 10 %, so logs
// stay readable. The core has a similar bar (flashmat/progress.h), but it lives in a torch
// library; the client must not link torch, hence this small one.
//
// Thread safety: safe to call from several threads (one mutex).
#pragma once

#include <chrono>
#include <cstdint>
#include <mutex>
#include <ostream>
#include <string>

namespace flashmat::client {

class ProgressBar {
 public:
  // interactive: 1 redraw in place, 0 plain lines, -1 detect (stderr is a terminal).
  ProgressBar(int64_t total, std::ostream& out, std::string label, int interactive = -1);

  void advance(bool failed);  // one more item finished
  void finish();              // the final line
  std::string line() const;   // current text, for tests

  // "42s", "3m05s", "2h07m".
  static std::string format_duration(double seconds);

 private:
  std::string line_locked() const;
  void draw_locked(bool final);

  using Clock = std::chrono::steady_clock;
  const int64_t total_;
  std::ostream& out_;
  const std::string label_;
  bool interactive_;
  mutable std::mutex mutex_;  // guards the counters and the stream
  int64_t done_ = 0, failed_ = 0;
  int last_decile_ = -1;
  bool finished_ = false;
  Clock::time_point start_, last_draw_;
};

}  // namespace flashmat::client
