// Huge pages in a program's environment (memory.h): added, other tunables kept, the user's
// own choice left alone.
#include "flashmat/base/memory.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace flashmat {
namespace {

struct Environment {
  std::vector<std::string> entries;
  std::vector<char*> pointers;
  explicit Environment(std::vector<std::string> e) : entries(std::move(e)) {
    for (auto& s : entries) pointers.push_back(s.data());
    pointers.push_back(nullptr);
  }
  char** get() { return pointers.data(); }
};

std::vector<std::string> with_huge_pages(std::vector<std::string> entries) {
  Environment env(std::move(entries));
  return huge_page_environment(env.get());
}

TEST(HugePages, AddedToAnEnvironmentWithoutThem) {
  EXPECT_EQ(with_huge_pages({"HOME=/root", "FLASHMAT_URL=http://127.0.0.1:1"}),
            (std::vector<std::string>{"HOME=/root", "FLASHMAT_URL=http://127.0.0.1:1",
                                      "GLIBC_TUNABLES=glibc.malloc.hugetlb=1"}));
  EXPECT_EQ(with_huge_pages({"GLIBC_TUNABLES="}),
            std::vector<std::string>{"GLIBC_TUNABLES=glibc.malloc.hugetlb=1"});
}

TEST(HugePages, OtherTunablesKeptAndTheUsersChoiceWins) {
  EXPECT_EQ(with_huge_pages({"GLIBC_TUNABLES=glibc.malloc.arena_max=2"}),
            std::vector<std::string>{"GLIBC_TUNABLES=glibc.malloc.arena_max=2:glibc.malloc.hugetlb=1"});
  EXPECT_EQ(with_huge_pages({"GLIBC_TUNABLES=glibc.malloc.hugetlb=0"}),
            std::vector<std::string>{"GLIBC_TUNABLES=glibc.malloc.hugetlb=0"});
}

TEST(HugePages, SetsHugePagesReadsOnlyTheTunablesVariable) {
  Environment off({"HOME=/root", "NOTE=glibc.malloc.hugetlb=1"});
  EXPECT_FALSE(sets_huge_pages(off.get()));
  Environment zero({"GLIBC_TUNABLES=glibc.malloc.hugetlb=0"});
  EXPECT_TRUE(sets_huge_pages(zero.get()));
  EXPECT_FALSE(sets_huge_pages(nullptr));
}

}  // namespace
}  // namespace flashmat
