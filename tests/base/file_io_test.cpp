// Atomic whole-file writes: the content, replacing a file, and the failure path.
#include "flashmat/base/file_io.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include "flashmat/base/error.h"

namespace flashmat {
namespace {

namespace fs = std::filesystem;

std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

class FileIo : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("flashmat-file-io-" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(FileIo, WritesAndReplacesWholeFiles) {
  const fs::path p = dir_ / "port";
  write_file_atomic(p.string(), std::string("8080\n"));
  EXPECT_EQ(read_text(p), "8080\n");
  write_file_atomic(p.string(), std::vector<uint8_t>{'4', '2'});
  EXPECT_EQ(read_text(p), "42");
  write_file_atomic(p.string(), std::string());
  EXPECT_EQ(read_text(p), "");
  EXPECT_FALSE(fs::exists(p.string() + ".tmp"));
}

TEST_F(FileIo, FailureIsAnIoErrorAndLeavesTheOldFile) {
  const fs::path p = dir_ / "kept";
  write_file_atomic(p.string(), std::string("old"));
  // A directory where the temporary would go: the write fails before the rename.
  fs::create_directories(p.string() + ".tmp");
  try {
    write_file_atomic(p.string(), std::string("new"));
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kIoError);
    EXPECT_NE(std::string(e.what()).find("kept.tmp"), std::string::npos) << e.what();
  }
  EXPECT_EQ(read_text(p), "old");
  EXPECT_THROW(write_file_atomic((dir_ / "no" / "such" / "dir").string(), std::string("x")),
               Error);
}

}  // namespace
}  // namespace flashmat
