// A text progress bar for long command-line jobs (dataset synthesis, training, the client's
// batch uploads): count, rate and ETA on one line, and failures where a job counts them. On a
// terminal the line is redrawn in place (at most every 100 ms); otherwise a plain line is
// printed every 10 % so logs stay readable.
//
// Thread safety: every member may be called from several threads (one mutex guards the
// counters and the stream's writes).
#pragma once

#include <chrono>
#include <cstdint>
#include <mutex>
#include <ostream>
#include <string>

namespace flashmat {

class ProgressBar {
 public:
  struct Options {
    std::string label;        // printed before the bar, e.g. "synth"
    std::string unit = "it";  // what is counted, e.g. "samples"
    int width = 30;           // characters of the bar itself
    int interactive = -1;     // 1: redraw in place, 0: plain lines, -1: detect a terminal
    bool count_failures = false;  // show "N failed" (for jobs whose items can fail)
  };

  // `total` <= 0 means unknown: the line shows the count and rate only.
  ProgressBar(int64_t total, std::ostream& out, Options options);
  ProgressBar(int64_t total, std::ostream& out);
  ~ProgressBar();  // finishes the line if finish() was not called

  void add(int64_t n = 1, int64_t failed = 0);  // n more done, `failed` of them failed
  void update(int64_t done);                     // absolute count
  void finish();                                 // final line with the total time

  int64_t done() const;
  double elapsed_seconds() const;
  // The text of the current line (without the carriage return), for tests and logs.
  std::string line() const;

  // "42s", "3m05s", "2h07m".
  static std::string format_duration(double seconds);

 private:
  std::string line_locked() const;
  void draw_locked(bool final);

  using Clock = std::chrono::steady_clock;
  int64_t total_;
  std::ostream& out_;
  Options options_;
  bool interactive_;
  mutable std::mutex mutex_;
  int64_t done_ = 0, failed_ = 0;
  int last_decile_ = -1;
  bool finished_ = false;
  Clock::time_point start_;
  Clock::time_point last_draw_;
};

}  // namespace flashmat
