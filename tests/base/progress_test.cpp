// Progress bar: formatting, the plain (non-terminal) mode that logs once per 10 %, failure
// counts and calls from several threads.
#include "flashmat/base/progress.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <sstream>
#include <thread>
#include <vector>

namespace flashmat {
namespace {

TEST(ProgressBar, FormatsDurations) {
  EXPECT_EQ(ProgressBar::format_duration(42), "42s");
  EXPECT_EQ(ProgressBar::format_duration(185), "3m05s");
  EXPECT_EQ(ProgressBar::format_duration(7620), "2h07m");
  EXPECT_EQ(ProgressBar::format_duration(-1), "?");
}

TEST(ProgressBar, LineShowsCountRateAndEta) {
  std::ostringstream out;
  ProgressBar bar(200, out, {"synth", "samples", 10, 0});
  bar.update(50);
  const std::string line = bar.line();
  EXPECT_NE(line.find("synth"), std::string::npos);
  EXPECT_NE(line.find("50/200 samples"), std::string::npos);
  EXPECT_NE(line.find("25%"), std::string::npos);
  EXPECT_NE(line.find("samples/s"), std::string::npos);
  EXPECT_NE(line.find("ETA"), std::string::npos);
  EXPECT_NE(line.find("[##........]"), std::string::npos);
  bar.update(200);
  bar.finish();
  EXPECT_NE(bar.line().find(" in "), std::string::npos);
}

TEST(ProgressBar, PlainModePrintsAboutOnceperTenPercent) {
  std::ostringstream out;
  {
    ProgressBar bar(1000, out, {"job", "it", 20, 0});
    for (int i = 1; i <= 1000; ++i) bar.add();
  }  // the destructor finishes the line
  const std::string text = out.str();
  const auto lines = std::count(text.begin(), text.end(), '\n');
  EXPECT_GE(lines, 10);
  EXPECT_LE(lines, 12);
  EXPECT_EQ(text.find('\r'), std::string::npos);
  EXPECT_NE(text.find("1000/1000"), std::string::npos);
}

TEST(ProgressBar, UnknownTotalShowsCountOnly) {
  std::ostringstream out;
  ProgressBar bar(0, out, {"", "steps", 20, 1});
  bar.update(7);
  EXPECT_NE(bar.line().find("7 steps"), std::string::npos);
  EXPECT_EQ(bar.line().find("ETA"), std::string::npos);
  bar.finish();
  EXPECT_NE(out.str().find('\r'), std::string::npos);  // interactive mode redraws in place
}

TEST(ProgressBar, CountsFailuresFromSeveralThreads) {
  std::ostringstream out;
  ProgressBar::Options o{"batch", "photos", 20, 0};
  o.count_failures = true;
  ProgressBar bar(400, out, o);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([&bar, t] {
      for (int i = 0; i < 100; ++i) bar.add(1, (t == 0 && i % 10 == 0) ? 1 : 0);
    });
  for (auto& t : threads) t.join();
  EXPECT_EQ(bar.done(), 400);
  bar.finish();
  EXPECT_NE(bar.line().find("400/400 photos"), std::string::npos) << bar.line();
  EXPECT_NE(bar.line().find("10 failed"), std::string::npos) << bar.line();
  // Every write is a whole line: no line interleaves another.
  std::istringstream lines(out.str());
  for (std::string line; std::getline(lines, line);)
    EXPECT_EQ(line.rfind("batch [", 0), 0u) << line;
}

TEST(ProgressBar, NoFailureCountUnlessAsked) {
  std::ostringstream out;
  ProgressBar bar(10, out, {"synth", "samples", 10, 0});
  bar.add(3, 1);
  EXPECT_EQ(bar.line().find("failed"), std::string::npos);
}

}  // namespace
}  // namespace flashmat
