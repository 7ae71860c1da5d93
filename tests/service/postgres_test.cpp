// Several flashmat-server processes on one PostgreSQL (started by the test, pg_cluster.h):
// roles, a shared queue with leases, kill -9 of either process during work, and the database
// itself stopped and restarted under load. Nothing accepted may be lost.
#include <set>

#include "pg_cluster.h"
#include "store_backends.h"
#include "test_support.h"

namespace flashmat::test {
namespace {

// The capture as any api server sees it (they share the database).
json capture_state(httplib::Client& c, const std::string& id) {
  auto r = c.Get(proto::capture_path(id).c_str());
  if (!r || r->status != 200) return json::object();
  return body_json(r);
}

bool all_done(httplib::Client& c, const std::vector<std::string>& ids) {
  for (const auto& id : ids)
    if (capture_state(c, id).value("state", "") != "done") return false;
  return true;
}

std::vector<std::string> upload_many(httplib::Client& c, int first_seed, int count) {
  std::vector<std::string> ids;
  for (int i = 0; i < count; ++i) {
    auto r = upload(c, jpeg_photo(first_seed + i, 320, 240));
    EXPECT_TRUE(r && r->status == 202) << (r ? r->body : "no response");
    if (r && r->status == 202) ids.push_back(body_json(r)["id"]);
  }
  return ids;
}

const std::vector<std::string> kFastLeases = {"--lease-ms", "1500", "--poll-ms", "50"};

std::vector<std::string> with(std::vector<std::string> a, const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

// An api server takes uploads, a worker process works them; kill -9 the worker mid-capture,
// then the api server: another worker finishes everything, a new api server serves it.
TEST(PostgresServers, ApiAndWorkerProcessesSurviveKillNineOfEither) {
  FLASHMAT_SKIP_WITHOUT_POSTGRES();
  auto backend = make_backend(StoreKind::kPostgres);
  TempDir dir;
  std::vector<std::string> ids;
  std::string victim;
  {
    ServerProcess api(dir, backend->db(), {"--role", "api", "--engine", "fake"}, "api1");
    auto c = api.client();
    EXPECT_EQ(body_json(c.Get("/readyz"))["workers"], 0);
    {
      ServerProcess worker(dir, backend->db(),
                           with({"--role", "worker", "--engine", "fake-slow", "--fake-delay-ms",
                                 "60000", "--workers", "1"},
                                kFastLeases),
                           "worker1");
      auto w = worker.client();
      EXPECT_EQ(w.Get("/healthz")->status, 200);
      EXPECT_EQ(w.Get("/v1/captures")->status, 404);  // a worker serves no API
      ids = upload_many(c, 700, 4);
      ASSERT_EQ(ids.size(), 4u);
      ASSERT_TRUE(wait_for(
          [&] { return capture_state(c, ids[0]).value("state", "") == "running"; },
          std::chrono::seconds(20)));
      victim = ids[0];
      worker.process().signal(SIGKILL);
      EXPECT_EQ(worker.process().wait(std::chrono::seconds(10)), 128 + SIGKILL);
    }
    EXPECT_EQ(capture_state(c, victim)["state"], "running");  // as the dead worker left it
    api.process().signal(SIGKILL);
    EXPECT_EQ(api.process().wait(std::chrono::seconds(10)), 128 + SIGKILL);
  }
  ServerProcess worker(dir, backend->db(),
                       with({"--role", "worker", "--engine", "fake", "--workers", "2"},
                            kFastLeases),
                       "worker2");
  ServerProcess api(dir, backend->db(), {"--role", "api", "--engine", "fake"}, "api2");
  auto c = api.client();
  EXPECT_TRUE(wait_for([&] { return all_done(c, ids); }, std::chrono::seconds(30)));
  EXPECT_EQ(capture_state(c, victim)["attempts"], 2);  // once before the kill, once after
  for (const auto& id : ids) EXPECT_EQ(c.Get(proto::map_path(id, "normal").c_str())->status, 200);
}

// Two servers that both accept and work: kill -9 one while it holds captures; the other
// takes them over once their leases lapse.
TEST(PostgresServers, TwoFullServersShareTheQueueAndTakeOverADeadOnesWork) {
  FLASHMAT_SKIP_WITHOUT_POSTGRES();
  auto backend = make_backend(StoreKind::kPostgres);
  TempDir dir;
  auto args = with({"--engine", "fake-slow", "--fake-delay-ms", "400", "--workers", "1"},
                   kFastLeases);
  ServerProcess a(dir, backend->db(), args, "a");
  auto ca = a.client();
  std::vector<std::string> ids;
  {
    ServerProcess b(dir, backend->db(), args, "b");
    auto cb = b.client();
    for (int i = 0; i < 4; ++i) {
      auto more = upload_many(i % 2 ? cb : ca, 800 + 10 * i, 2);
      ids.insert(ids.end(), more.begin(), more.end());
    }
    ASSERT_EQ(ids.size(), 8u);
    // Both servers' captures are visible from either (one database).
    EXPECT_EQ(capture_state(ca, ids[2])["id"], ids[2]);
    ASSERT_TRUE(wait_for([&] { return b.stderr_text().find("\"capture_done\"") != std::string::npos; },
                         std::chrono::seconds(20)));
    b.process().signal(SIGKILL);
    EXPECT_EQ(b.process().wait(std::chrono::seconds(10)), 128 + SIGKILL);
  }
  EXPECT_TRUE(wait_for([&] { return all_done(ca, ids); }, std::chrono::seconds(40)));
  std::set<std::string> distinct(ids.begin(), ids.end());
  EXPECT_EQ(distinct.size(), ids.size());
}

// The database goes away under load: requests get 503 store-unavailable with Retry-After
// (never 500, never a lost capture), and everything resumes when it is back.
TEST(PostgresServers, ADatabaseRestartMidLoadLosesNothing) {
  FLASHMAT_SKIP_WITHOUT_POSTGRES();
  PgCluster cluster;  // its own: this test stops it
  TempDir dir;
  ServerProcess s(dir, cluster.url(),
                  with({"--engine", "fake-slow", "--fake-delay-ms", "300", "--workers", "1"},
                       kFastLeases),
                  "server");
  auto c = s.client();
  auto ids = upload_many(c, 900, 4);
  ASSERT_EQ(ids.size(), 4u);
  cluster.stop();
  auto refused = upload(c, jpeg_photo(950, 320, 240));
  ASSERT_TRUE(refused);
  EXPECT_EQ(refused->status, 503) << refused->body;
  EXPECT_EQ(problem_slug(refused), "store-unavailable");
  EXPECT_TRUE(refused->has_header("Retry-After"));
  auto list = c.Get("/v1/captures");
  EXPECT_EQ(list->status, 503);
  EXPECT_EQ(c.Get("/readyz")->status, 503);
  EXPECT_EQ(c.Get("/healthz")->status, 200);  // alive, just not ready
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // workers keep retrying
  cluster.start();
  EXPECT_TRUE(wait_for([&] { return c.Get("/readyz")->status == 200; }, std::chrono::seconds(20)));
  auto more = upload_many(c, 960, 2);
  ids.insert(ids.end(), more.begin(), more.end());
  EXPECT_TRUE(wait_for([&] { return all_done(c, ids); }, std::chrono::seconds(40)));
  EXPECT_EQ(s.process().running(), true);
}

// The in-process service on PostgreSQL: the API's main paths behave as on SQLite.
TEST(PostgresServers, TheApiOnPostgres) {
  FLASHMAT_SKIP_WITHOUT_POSTGRES();
  auto backend = make_backend(StoreKind::kPostgres);
  InProcessServer server({}, backend->db());
  auto c = server.client();
  auto first = upload(c, jpeg_photo(1000));
  ASSERT_EQ(first->status, 202) << first->body;
  std::string id = body_json(first)["id"];
  auto again = upload(c, jpeg_photo(1000));
  EXPECT_EQ(again->status, 200);  // a duplicate
  EXPECT_EQ(body_json(again)["id"], id);
  EXPECT_EQ(wait_capture(c, id)["state"], "done");
  auto normal = c.Get(proto::map_path(id, "normal").c_str());
  ASSERT_EQ(normal->status, 200);
  auto etag = normal->get_header_value("ETag");
  auto cached = c.Get(proto::map_path(id, "normal").c_str(), {{"If-None-Match", etag}});
  EXPECT_EQ(cached->status, 304);
  EXPECT_EQ(c.Get(proto::zip_path(id).c_str())->status, 200);
  auto list = body_json(c.Get("/v1/captures"));
  ASSERT_EQ(list["items"].size(), 1u);
  EXPECT_EQ(c.Delete(proto::capture_path(id).c_str())->status, 204);
  EXPECT_EQ(c.Get(proto::capture_path(id).c_str())->status, 404);
}


// Two servers, one database: what one stores the other serves; a delete through one is seen
// by the other at once, even for maps the other holds in its output cache.
TEST(PostgresServers, ADeleteThroughOneServerIsSeenByTheOther) {
  FLASHMAT_SKIP_WITHOUT_POSTGRES();
  auto backend = make_backend(StoreKind::kPostgres);
  InProcessServer a({}, backend->db());
  InProcessServer b({}, backend->db());
  auto ca = a.client();
  auto cb = b.client();
  auto r = upload(ca, jpeg_photo(1100));
  ASSERT_EQ(r->status, 202) << r->body;
  std::string id = body_json(r)["id"];
  ASSERT_EQ(wait_capture(cb, id)["state"], "done");
  auto from_a = ca.Get(proto::map_path(id, "normal").c_str());
  auto from_b = cb.Get(proto::map_path(id, "normal").c_str());
  ASSERT_EQ(from_a->status, 200);
  ASSERT_EQ(from_b->status, 200);
  EXPECT_EQ(from_a->body, from_b->body);
  EXPECT_EQ(from_a->get_header_value("ETag"), from_b->get_header_value("ETag"));
  EXPECT_EQ(cb.Delete(proto::capture_path(id).c_str())->status, 204);
  EXPECT_EQ(ca.Get(proto::map_path(id, "normal").c_str())->status, 404);  // cached, yet gone
  EXPECT_EQ(ca.Get(proto::capture_path(id).c_str())->status, 404);
}


// A worker process learns of uploads through another server from the database (NOTIFY), not
// by polling: with polling set to a minute, it still starts them at once.
TEST(PostgresServers, WorkersHearOfUploadsThroughOtherServersAtOnce) {
  FLASHMAT_SKIP_WITHOUT_POSTGRES();
  auto backend = make_backend(StoreKind::kPostgres);
  TempDir dir;
  ServerProcess worker(dir, backend->db(),
                       {"--role", "worker", "--engine", "fake", "--workers", "1", "--poll-ms",
                        "60000"},
                       "worker");
  ServerProcess api(dir, backend->db(), {"--role", "api", "--engine", "fake"}, "api");
  auto c = api.client();
  for (int round = 0; round < 3; ++round) {
    auto ids = upload_many(c, 1200 + 10 * round, 2);
    ASSERT_EQ(ids.size(), 2u);
    EXPECT_TRUE(wait_for([&] { return all_done(c, ids); }, std::chrono::seconds(20))) << round;
  }
}

}  // namespace
}  // namespace flashmat::test
