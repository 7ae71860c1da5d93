// The upload decode budget (decode_budget.h): leases in bytes, waits bounded, whole-budget
// requests, and a server whose budget is smaller than one photo still taking it.
#include <gtest/gtest.h>

#include <thread>

#include "http/decode_budget.h"
#include "test_support.h"

namespace flashmat::test {
namespace {

using namespace std::chrono_literals;
using server::DecodeBudget;

TEST(DecodeBudget, LeasesAreBoundedAndReturned) {
  DecodeBudget budget(1000);
  {
    DecodeBudget::Lease a = budget.acquire(600, 0ms);
    ASSERT_TRUE(a);
    EXPECT_EQ(budget.available(), 400);
    EXPECT_FALSE(budget.acquire(600, 20ms));  // does not fit, and nothing is returned
    DecodeBudget::Lease b = budget.acquire(400, 0ms);
    EXPECT_TRUE(b);
    EXPECT_EQ(budget.available(), 0);
  }
  EXPECT_EQ(budget.available(), 1000);
}

TEST(DecodeBudget, AWaitingLeaseGetsReturnedBytes) {
  DecodeBudget budget(1000);
  DecodeBudget::Lease held = budget.acquire(1000, 0ms);
  std::thread release([&] {
    std::this_thread::sleep_for(50ms);
    held = {};
  });
  DecodeBudget::Lease next = budget.acquire(500, 10s);  // bounded; returned after ~50 ms
  release.join();
  EXPECT_TRUE(next);
  EXPECT_EQ(budget.available(), 500);
}

TEST(DecodeBudget, MoreThanTheWholeBudgetWaitsForAllOfIt) {
  DecodeBudget budget(1000);
  {
    DecodeBudget::Lease huge = budget.acquire(1 << 30, 0ms);
    ASSERT_TRUE(huge);
    EXPECT_EQ(budget.available(), 0);
  }
  EXPECT_EQ(budget.available(), 1000);
  EXPECT_EQ(DecodeBudget::estimate(7000, 7000), int64_t(7000) * 7000 * 20);
}

TEST(DecodeBudget, AServerWithABudgetUnderOnePhotoStillTakesIt) {
  ServerSetup setup;
  setup.config.decode_budget_bytes = 1;
  InProcessServer server(setup);
  httplib::Client c = server.client();
  auto r = upload(c, jpeg_photo(3));
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 202) << r->body;
  auto again = upload(c, png_photo(4));
  ASSERT_TRUE(again);
  EXPECT_EQ(again->status, 202) << again->body;
}

}  // namespace
}  // namespace flashmat::test
