// Backpressure: a full queue refuses uploads with 503 + Retry-After, /readyz says so, and
// every capture accepted before still completes, also when the store fails for a while.
#include <sqlite3.h>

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
  std::vector<int> refused;  // the photos' seeds
  for (int i = 0; i < 4; ++i) {
    auto r = upload(c, jpeg_photo(100 + i));
    ASSERT_TRUE(r);
    if (r->status == 202) {
      accepted.push_back(body_json(r)["id"]);
    } else {
      ASSERT_EQ(r->status, 503) << r->body;
      EXPECT_EQ(problem_slug(r), "queue-full");
      EXPECT_EQ(r->get_header_value("Retry-After"), "7");
      refused.push_back(100 + i);
    }
  }
  ASSERT_GE(refused.size(), 1u);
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
  // Room again: a refused photo is accepted now. (Which one was refused depends on how fast
  // the uploads went: on a loaded machine the worker may finish one before the last upload.)
  EXPECT_EQ(upload(c, jpeg_photo(refused.front()))->status, 202);
}

TEST(Queue, AFullQueueRefusesBeforeDecodingAndABadPhotoFreesItsSlot) {
  InProcessServer server(slow_single_worker(1500, 1));
  auto c = server.client();
  std::string truncated = jpeg_photo(110);
  truncated.resize(truncated.size() / 3);  // would be 422 corrupt-image once decoded
  // One running, one queued: full.
  std::vector<std::string> accepted;
  for (int i = 0; i < 3 && accepted.size() < 2; ++i) {
    auto r = upload(c, jpeg_photo(111 + i));
    ASSERT_TRUE(r);
    if (r->status == 202) accepted.push_back(body_json(r)["id"]);
  }
  ASSERT_TRUE(
      wait_for([&] { return body_json(c.Get("/readyz"))["readiness"]["queue_depth"] == 1; }));
  auto refused = upload(c, truncated);
  ASSERT_TRUE(refused);
  EXPECT_EQ(refused->status, 503) << refused->body;  // admission first: it was never decoded
  EXPECT_EQ(problem_slug(refused), "queue-full");
  for (const auto& id : accepted)
    EXPECT_EQ(wait_capture(c, id, std::chrono::seconds(30))["state"], "done");
  // With room, the bad photo is decoded and refused, and its reserved slot is given back.
  auto bad = upload(c, truncated);
  EXPECT_EQ(bad->status, 422) << bad->body;
  EXPECT_EQ(problem_slug(bad), "corrupt-image");
  auto ready = c.Get("/readyz");  // ready again: the refused photo holds no slot
  EXPECT_EQ(ready->status, 200);
  EXPECT_EQ(body_json(ready)["queue_depth"], 0);
  EXPECT_EQ(upload(c, jpeg_photo(119))->status, 202);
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

// Runs SQL on the server's database from outside, as another process would.
void exec_sql(const std::string& db, const std::string& sql) {
  sqlite3* h = nullptr;
  ASSERT_EQ(sqlite3_open(db.c_str(), &h), SQLITE_OK);
  sqlite3_busy_timeout(h, 10000);
  char* err = nullptr;
  int rc = sqlite3_exec(h, sql.c_str(), nullptr, nullptr, &err);
  std::string msg = err ? err : "";
  sqlite3_free(err);
  sqlite3_close(h);
  ASSERT_EQ(rc, SQLITE_OK) << msg;
}

// A claim's retry names no capture: the worker does not know which one it will get.
bool logged_retry(const InProcessServer& server, const std::string& id, const std::string& op) {
  for (const auto& e : server.log())
    if (e.value("event", "") == "store_retry" &&
        e.value("capture", "") == (op == "claim" ? "" : id) && e.value("operation", "") == op)
      return true;
  return false;
}

// A trigger makes one worker transition fail (as a full disk would) until it is dropped: the
// capture is retried, not lost until a restart.
TEST(Queue, StoreFailuresInTheWorkerAreRetriedUntilTheyPass) {
  InProcessServer server;
  // The fault is injected with a SQLite trigger; PostgreSQL outages: postgres_test.cpp.
  if (server::is_postgres_url(server.db_path())) GTEST_SKIP() << "SQLite fault injection";
  auto c = server.client();
  struct Case {
    std::string state, operation, stuck_in;
  };
  int seed = 300;
  for (const Case& k :
       {Case{"running", "claim", "queued"}, Case{"done", "complete", "running"}}) {
    exec_sql(server.db_path(), "CREATE TRIGGER fail_" + k.state +
                                   " BEFORE UPDATE OF state ON captures WHEN NEW.state = '" +
                                   k.state + "' BEGIN SELECT RAISE(ABORT, 'injected'); END;");
    auto r = upload(c, jpeg_photo(seed++));
    ASSERT_EQ(r->status, 202) << r->body;
    std::string id = body_json(r)["id"];
    EXPECT_TRUE(
        wait_for([&] { return logged_retry(server, id, k.operation); }, std::chrono::seconds(10)))
        << k.operation;
    EXPECT_EQ(body_json(c.Get(proto::capture_path(id).c_str()))["state"], k.stuck_in);
    exec_sql(server.db_path(), "DROP TRIGGER fail_" + k.state);
    EXPECT_EQ(wait_capture(c, id, std::chrono::seconds(15))["state"], "done") << k.operation;
  }
}

}  // namespace
}  // namespace flashmat::test
