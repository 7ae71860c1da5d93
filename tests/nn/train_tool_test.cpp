// flashmat-train end to end: every loss-term flag reaches the loss (its weight is recorded in
// the exported weights, and it changes the logged loss), and bad values are refused.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include "flashmat/model/weights.h"

namespace fs = std::filesystem;

namespace flashmat {
namespace {

const std::string kTool = FLASHMAT_BINARY_DIR "/core/flashmat-train";

class TrainToolTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(fs::exists(kTool)) << "build flashmat-train first: " << kTool;
    dir_ = fs::temp_directory_path() /
           ("flashmat-train-test-" + std::to_string(::getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // One step of a tiny network on one thread, into dir_/name; the exit status, with stdout
  // and stderr in out_ and err_.
  int train(const std::string& name, const std::string& args) {
    const std::string cmd = kTool +
                            " --width 0.125 --depth 3 --resolution 32 --batch 2 --steps 1"
                            " --eval-samples 0 --threads 1 --seed 4 --loss mixed " +
                            args + " --out " + (dir_ / name).string() + " > " +
                            (dir_ / "out.txt").string() + " 2> " + (dir_ / "err.txt").string();
    const int status = std::system(cmd.c_str());
    out_ = read(dir_ / "out.txt");
    err_ = read(dir_ / "err.txt");
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  // The loss of step 1 as logged to stderr ("step 1 loss X ...").
  double logged_loss() const {
    const auto at = err_.find("step 1 loss ");
    return at == std::string::npos ? -1 : std::stod(err_.substr(at + 12));
  }
  static std::string read(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  }

  fs::path dir_;
  std::string out_, err_;
};

TEST_F(TrainToolTest, EveryLossTermFlagReachesTheLoss) {
  ASSERT_EQ(train("plain", ""), 0) << err_;
  const double plain = logged_loss();
  ASSERT_GT(plain, 0) << err_;
  for (const std::string term : {"normal", "diffuse", "specular", "imprint", "grain"}) {
    SCOPED_TRACE(term);
    ASSERT_EQ(train(term, "--" + term + "-weight 20"), 0) << err_;
    // The same seed draws the same batch and lights: only the term's weight differs.
    EXPECT_GT(logged_loss(), plain + 1e-3) << err_;
    ModelInfo info;
    load_model((dir_ / term / "model.safetensors").string(), &info);
    ASSERT_EQ(info.extra.count(term + "_weight"), 1u);
    EXPECT_EQ(std::stod(info.extra[term + "_weight"]), 20.0);
  }
}

TEST_F(TrainToolTest, RefusesANegativeOrHugeTermWeight) {
  for (const std::string value : {"-1", "1000", "lots"}) {
    EXPECT_EQ(train("bad", "--grain-weight " + value), 2) << value << err_;
    EXPECT_NE(err_.find("--grain-weight"), std::string::npos) << err_;
  }
}

}  // namespace
}  // namespace flashmat
