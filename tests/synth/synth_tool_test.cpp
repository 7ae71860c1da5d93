// flashmat-synth end to end: dataset files, determinism across thread counts, contact sheets,
// and readable failures for bad arguments.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

namespace fs = std::filesystem;

namespace {

const std::string kTool = FLASHMAT_BINARY_DIR "/core/flashmat-synth";

class SynthToolTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(fs::exists(kTool)) << "build flashmat-synth first: " << kTool;
    dir_ = fs::temp_directory_path() /
           ("flashmat-synth-test-" + std::to_string(::getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Exit status of the tool with `args`; stderr goes to dir_/stderr.txt.
  int run(const std::string& args) {
    const std::string cmd = kTool + " " + args + " > " + (dir_ / "stdout.txt").string() + " 2> " +
                            (dir_ / "stderr.txt").string();
    const int status = std::system(cmd.c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  std::string stderr_text() const { return read(dir_ / "stderr.txt"); }
  static std::string read(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  }
  static std::vector<fs::path> pngs(const fs::path& dir) {
    std::vector<fs::path> out;
    for (const auto& e : fs::directory_iterator(dir)) {
      if (e.path().extension() == ".png") out.push_back(e.path());
    }
    std::sort(out.begin(), out.end());
    return out;
  }

  fs::path dir_;
};

TEST_F(SynthToolTest, WritesOneFiveTilePngPerSample) {
  ASSERT_EQ(run("--count 3 --seed 1 --size 64 --quiet --out " + (dir_ / "data").string()), 0)
      << stderr_text();
  const auto files = pngs(dir_ / "data");
  ASSERT_EQ(files.size(), 3u);
  for (const auto& f : files) {
    cv::Mat img = cv::imread(f.string(), cv::IMREAD_UNCHANGED);
    ASSERT_FALSE(img.empty()) << f;
    EXPECT_EQ(img.rows, 64);
    EXPECT_EQ(img.cols, 5 * 64);
    EXPECT_EQ(img.channels(), 3);
  }
}

TEST_F(SynthToolTest, OutputDependsOnTheSeedOnlyNotOnThreads) {
  ASSERT_EQ(run("--count 10 --seed 5 --size 32 --threads 1 --quiet --out " + (dir_ / "a").string()),
            0)
      << stderr_text();
  ASSERT_EQ(run("--count 10 --seed 5 --size 32 --threads 2 --quiet --out " + (dir_ / "b").string()),
            0)
      << stderr_text();
  ASSERT_EQ(run("--count 10 --seed 6 --size 32 --quiet --out " + (dir_ / "c").string()), 0);
  const auto a = pngs(dir_ / "a"), b = pngs(dir_ / "b"), c = pngs(dir_ / "c");
  ASSERT_EQ(a.size(), 10u);
  ASSERT_EQ(b.size(), 10u);
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].filename(), b[i].filename());
    EXPECT_EQ(read(a[i]), read(b[i])) << a[i];
  }
  EXPECT_NE(read(a[0]), read(c[0]));
}

TEST_F(SynthToolTest, ProgressGoesToStderr) {
  ASSERT_EQ(run("--count 2 --size 32 --out " + (dir_ / "p").string()), 0);
  EXPECT_NE(stderr_text().find("2/2 samples"), std::string::npos) << stderr_text();
}

TEST_F(SynthToolTest, WritesContactSheets) {
  ASSERT_EQ(run("--contact-sheet " + dir_.string() + " --classes wood,metal --rows 2 --tile 32"), 0)
      << stderr_text();
  for (const char* name : {"materials-wood.png", "materials-metal.png"}) {
    cv::Mat img = cv::imread((dir_ / name).string());
    ASSERT_FALSE(img.empty()) << name;
    EXPECT_EQ(img.rows, 2 * 32);
    EXPECT_EQ(img.cols, 5 * 32);
  }
  // A generator version's material parameters apply: version 11 draws rift-sawn woods, so
  // its wood sheet differs from the default's for the same seed; its metals (drawn first) do
  // not.
  const fs::path v6 = dir_ / "v6", v11 = dir_ / "v11";
  for (const auto& [out, version] : {std::pair{v6, 6}, std::pair{v11, 11}}) {
    ASSERT_EQ(run("--contact-sheet " + out.string() + " --classes metal,wood --rows 2 --tile 32" +
                  " --generator-version " + std::to_string(version)),
              0)
        << stderr_text();
  }
  auto same = [&](const char* name) {
    cv::Mat a = cv::imread((v6 / name).string()), b = cv::imread((v11 / name).string());
    return !a.empty() && a.size() == b.size() && cv::norm(a, b, cv::NORM_INF) == 0;
  };
  EXPECT_FALSE(same("materials-wood.png"));
  EXPECT_TRUE(same("materials-metal.png"));
}

TEST_F(SynthToolTest, ListsParameters) {
  ASSERT_EQ(run("--list-parameters"), 0);
  const std::string out = read(dir_ / "stdout.txt");
  EXPECT_NE(out.find("### wood"), std::string::npos);
  EXPECT_NE(out.find("`ring_frequency`"), std::string::npos);
}

TEST_F(SynthToolTest, BadArgumentsFailWithAMessage) {
  const std::string out = " --out " + (dir_ / "x").string();
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"--count 0" + out, "--count"},
      {"--count abc" + out, "--count"},
      {"--count 2", "--out"},
      {"--count 2 --classes velvet" + out, "velvet"},
      {"--count 2 --jpeg-prob 2" + out, "--jpeg-prob"},
      {"--count 2 --bogus" + out, "--bogus"},
      {"--count 2 --size" + out.substr(0, 0), "needs a value"},
      {"", "choose one"},
  };
  for (const auto& [args, expected] : cases) {
    SCOPED_TRACE(args);
    EXPECT_NE(run(args), 0);
    EXPECT_NE(stderr_text().find(expected), std::string::npos) << stderr_text();
  }
  EXPECT_FALSE(fs::exists(dir_ / "x"));
}

TEST_F(SynthToolTest, UnwritableOutputIsAnIoError) {
  std::ofstream(dir_ / "file") << "not a directory";
  EXPECT_EQ(run("--count 1 --size 32 --quiet --out " + (dir_ / "file" / "sub").string()), 1);
  EXPECT_NE(stderr_text().find("io-error"), std::string::npos) << stderr_text();
}

}  // namespace
