// Backpressure: a full queue refuses uploads with 503 + Retry-After, /readyz says so, and
// every capture accepted before still completes.
#include "test_support.h"

namespace flashmat::test {
namespace {

TEST(Queue, FullQueueAnswers503WithRetryAfterAndDropsNothing) {
  ServerSetup setup = slow_single_worker(1000, 2);  // 1 s: far longer than an upload
  setup.config.retry_after_s = 7;
  InProcessServer server(setup);
  auto c = server.client();

  // One capture running and two queued fill it: of four uploads, at least one is refused.
  std::vector<std::string> accepted;
  int refused = 0;
  for (int i = 0; i < 4; ++i) {
    auto r = upload(c, jpeg_photo(100 + i));
    ASSERT_TRUE(r);
    if (r->status == 202) {
      accepted.push_back(body_json(r)["id"]);
    } else {
      ASSERT_EQ(r->status, 503) << r->body;
      EXPECT_EQ(problem_slug(r), "queue-full");
      EXPECT_EQ(r->get_header_value("Retry-After"), "7");
      ++refused;
    }
  }
  EXPECT_GE(refused, 1);
  EXPECT_GE(accepted.size(), 2u);

  auto ready = c.Get("/readyz");
  ASSERT_EQ(ready->status, 503);
  json problem = body_json(ready);
  EXPECT_EQ(problem["type"], proto::problem_type("not-ready"));
  EXPECT_EQ(problem["readiness"]["queue_depth"], 2);
  EXPECT_EQ(problem["readiness"]["ready"], false);

  for (const auto& id : accepted)
    EXPECT_EQ(wait_capture(c, id, std::chrono::seconds(30))["state"], "done") << id;
  EXPECT_EQ(c.Get("/readyz")->status, 200);
  // Room again: a refused photo is accepted now.
  EXPECT_EQ(upload(c, jpeg_photo(103))->status, 202);
}

TEST(Queue, DuplicatesAreAnsweredEvenWhenTheQueueIsFull) {
  InProcessServer server(slow_single_worker(1500, 1));
  auto c = server.client();
  std::string photo = jpeg_photo(200);
  auto first = upload(c, photo);
  ASSERT_EQ(first->status, 202);
  for (int i = 0; i < 3; ++i) upload(c, jpeg_photo(201 + i));  // fill it
  auto again = upload(c, photo);
  EXPECT_EQ(again->status, 200);  // no new work, so no queue slot needed
  EXPECT_EQ(body_json(again)["id"], body_json(first)["id"]);
}

}  // namespace
}  // namespace flashmat::test
