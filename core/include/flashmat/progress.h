// A text progress bar for long command-line jobs (dataset synthesis, training): count, rate
// and ETA on one line. On a terminal the line is redrawn in place (at most every 100 ms);
// otherwise a plain line is printed every 10 % so logs stay readable. Torch-free.
//
// Not thread-safe: call it from one thread (the one collecting results).
#pragma once

#include <chrono>
#include <cstdint>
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
  };

  // `total` <= 0 means unknown: the line shows the count and rate only.
  ProgressBar(int64_t total, std::ostream& out, Options options);
  ProgressBar(int64_t total, std::ostream& out);
  ~ProgressBar();  // finishes the line if finish() was not called

  void add(int64_t n = 1) { update(done_ + n); }
  void update(int64_t done);  // absolute count
  void finish();              // final line with the total time

  int64_t done() const { return done_; }
  double elapsed_seconds() const;
  // The text of the current line (without the carriage return), for tests and logs.
  std::string line() const;

  // "42s", "3m05s", "2h07m".
  static std::string format_duration(double seconds);

 private:
  void draw(bool final);

  using Clock = std::chrono::steady_clock;
  int64_t total_;
  std::ostream& out_;
  Options options_;
  bool interactive_;
  int64_t done_ = 0;
  int last_decile_ = -1;
  bool finished_ = false;
  Clock::time_point start_;
  Clock::time_point last_draw_;
};

}  // namespace flashmat
