// The store contract (store.h), one suite run against both stores: a real SQLite file and a
// real PostgreSQL (a throwaway cluster the test starts, store_backends.h). What differs by
// design (recovery at start) is tested per store at the end.
#include <set>
#include <thread>

#include "crypto.h"
#include "store_backends.h"
#include "test_support.h"

namespace flashmat::test {
namespace {

using server::InsertOutcome;
using server::Store;

server::NewCapture new_capture(const std::vector<uint8_t>& photo, const std::string& tenant,
                               const std::string& sha,
                               std::optional<std::string> key = std::nullopt) {
  server::NewCapture n;
  n.id = server::new_capture_id();
  n.tenant = tenant;
  n.content_sha256 = sha;
  n.photo_bytes = &photo;
  n.idempotency_key = std::move(key);
  return n;
}

constexpr int64_t kLease = 60000;

class StoreSuite : public ::testing::TestWithParam<StoreKind> {
 protected:
  void SetUp() override {
    backend_ = make_backend(GetParam());
    if (!backend_) GTEST_SKIP() << skip_reason(GetParam());
    store_ = backend_->open();
  }
  Store& store() { return *store_; }

  std::unique_ptr<StoreBackend> backend_;
  std::unique_ptr<Store> store_;
};

TEST_P(StoreSuite, StateMachineAndDeletion) {
  std::vector<uint8_t> photo = {1, 2, 3, 0, 255};
  auto r = store().insert(new_capture(photo, "t", "sha-a"));
  ASSERT_EQ(r.outcome, InsertOutcome::kCreated);
  std::string id = r.capture->id;
  EXPECT_EQ(r.capture->state, proto::CaptureState::kQueued);
  EXPECT_EQ(store().photo(id), photo);
  EXPECT_FALSE(store().complete(id, "w", {}, {}, "m", false, std::nullopt));  // not running yet
  auto claimed = store().claim("w", kLease, 3);
  ASSERT_TRUE(claimed);
  EXPECT_EQ(claimed->id, id);
  EXPECT_EQ(claimed->state, proto::CaptureState::kRunning);
  EXPECT_EQ(claimed->attempts, 1);
  EXPECT_FALSE(store().claim("w2", kLease, 3));  // nothing else queued
  std::vector<uint8_t> png(70000);
  for (size_t i = 0; i < png.size(); ++i) png[i] = uint8_t(i * 31 + 7);  // every byte value
  proto::RefinementReport refinement;
  refinement.budget = 28;
  refinement.renders = 28;
  refinement.questioned = refinement.dielectric = true;
  refinement.finish_roughness = 0.3125;
  refinement.network_score = 0.75;
  refinement.dielectric_score = 0.0625;
  refinement.exposure = {1.5, 0.25, 2};
  refinement.photo_error_before = 0.5;
  refinement.photo_error_after = 0.125;
  EXPECT_TRUE(store().complete(id, "w", {server::make_output("normal.png", "image/png", png)},
                               {{"total", 1.5}}, "model", true, refinement));
  auto done = store().find("t", id);
  ASSERT_TRUE(done);
  EXPECT_EQ(done->state, proto::CaptureState::kDone);
  EXPECT_EQ(done->attempts, 1);
  EXPECT_EQ(done->model, "model");
  EXPECT_EQ(done->model_trained, true);
  EXPECT_DOUBLE_EQ(done->timings.at("total"), 1.5);
  EXPECT_EQ(done->refinement, refinement);
  ASSERT_TRUE(done->finished_ms);
  auto out = store().output(id, "normal.png");
  ASSERT_TRUE(out);
  EXPECT_EQ(out->bytes, png);
  EXPECT_EQ(out->content_type, "image/png");
  EXPECT_EQ(store().output_etag(id, "normal.png"), out->etag);
  EXPECT_FALSE(store().output(id, "missing.png"));
  EXPECT_FALSE(store().find("other-tenant", id));
  EXPECT_EQ(store().find_any_tenant(id)->tenant, "t");
  EXPECT_FALSE(store().remove("other-tenant", id));
  EXPECT_TRUE(store().remove("t", id));
  EXPECT_FALSE(store().remove("t", id));
  EXPECT_FALSE(store().photo(id));
  EXPECT_FALSE(store().output(id, "normal.png"));  // cascaded
  EXPECT_FALSE(store().find_any_tenant(id));
}

TEST_P(StoreSuite, ClaimsOldestFirstAndOnlyTheLeaseHolderFinishes) {
  std::vector<uint8_t> photo = {1};
  std::string a = store().insert(new_capture(photo, "t", "a")).capture->id;
  std::string b = store().insert(new_capture(photo, "t", "b")).capture->id;
  EXPECT_EQ(store().count_queued(), 2);
  EXPECT_EQ(store().claim("w1", kLease, 3)->id, a);
  EXPECT_EQ(store().claim("w2", kLease, 3)->id, b);
  EXPECT_FALSE(store().claim("w3", kLease, 3));
  EXPECT_EQ(store().count_queued(), 0);
  EXPECT_EQ(store().count_by_state()[proto::CaptureState::kRunning], 2);
  // Another worker's capture: no finishing it, no renewing it.
  EXPECT_FALSE(store().complete(a, "w2", {}, {}, "m", false, std::nullopt));
  EXPECT_FALSE(store().fail(a, "w2", "processing-failed", "x", {}));
  EXPECT_FALSE(store().requeue(a, "w2"));
  EXPECT_FALSE(store().renew(a, "w2", kLease));
  EXPECT_TRUE(store().renew(a, "w1", kLease));
  EXPECT_TRUE(store().requeue(b, "w2"));
  EXPECT_FALSE(store().requeue(b, "w2"));  // no longer running
  EXPECT_EQ(store().count_queued(), 1);
  auto again = store().claim("w3", kLease, 3);
  EXPECT_EQ(again->id, b);
  EXPECT_EQ(again->attempts, 2);
  EXPECT_TRUE(store().fail(b, "w3", "invalid-photo", "bad", {{"total", 2.0}}));
  auto failed = store().find("t", b);
  EXPECT_EQ(failed->state, proto::CaptureState::kFailed);
  EXPECT_EQ(failed->error_slug, "invalid-photo");
  EXPECT_EQ(failed->error_detail, "bad");
  EXPECT_TRUE(store().complete(a, "w1", {}, {}, "m", false, std::nullopt));
  auto counts = store().count_by_state();
  EXPECT_EQ(counts[proto::CaptureState::kQueued], 0);
  EXPECT_EQ(counts[proto::CaptureState::kRunning], 0);
  EXPECT_EQ(counts[proto::CaptureState::kDone], 1);
  EXPECT_EQ(counts[proto::CaptureState::kFailed], 1);
}

// A worker that dies stops renewing: its capture goes to the next claimant, and after
// max_attempts starts it fails instead of killing workers forever.
TEST_P(StoreSuite, ALapsedLeaseIsClaimedAgainUntilMaxAttempts) {
  std::vector<uint8_t> photo = {1};
  std::string a = store().insert(new_capture(photo, "t", "a")).capture->id;
  const int64_t short_lease = 50;
  auto lapse = [] { std::this_thread::sleep_for(std::chrono::milliseconds(120)); };
  EXPECT_EQ(store().claim("w1", short_lease, 3)->id, a);
  EXPECT_FALSE(store().claim("w2", short_lease, 3));  // still held
  lapse();
  auto second = store().claim("w2", short_lease, 3);
  ASSERT_TRUE(second);
  EXPECT_EQ(second->attempts, 2);
  EXPECT_FALSE(store().complete(a, "w1", {}, {}, "m", false, std::nullopt));  // w1 lost it
  EXPECT_FALSE(store().renew(a, "w1", kLease));
  lapse();
  EXPECT_EQ(store().claim("w3", short_lease, 3)->attempts, 3);
  lapse();
  EXPECT_FALSE(store().claim("w4", short_lease, 3));
  auto failed = store().find("t", a);
  EXPECT_EQ(failed->state, proto::CaptureState::kFailed);
  EXPECT_EQ(failed->error_slug, "processing-crashed");
  EXPECT_EQ(failed->attempts, 3);
}

TEST_P(StoreSuite, IdempotencyKeysAndDeduplication) {
  std::vector<uint8_t> photo = {1};
  auto first = store().insert(new_capture(photo, "t", "same", "k1"));
  ASSERT_EQ(first.outcome, InsertOutcome::kCreated);
  auto replay = store().insert(new_capture(photo, "t", "same", "k1"));
  EXPECT_EQ(replay.outcome, InsertOutcome::kReplayed);
  EXPECT_EQ(replay.capture->id, first.capture->id);
  EXPECT_EQ(store().find_existing("t", std::string("k1"), "same").outcome,
            InsertOutcome::kReplayed);
  EXPECT_EQ(store().insert(new_capture(photo, "t", "different", "k1")).outcome,
            InsertOutcome::kKeyConflict);
  auto dup = store().insert(new_capture(photo, "t", "same"));
  EXPECT_EQ(dup.outcome, InsertOutcome::kDuplicate);
  EXPECT_EQ(dup.capture->id, first.capture->id);
  // A duplicate under a new key records the key: the same key on another photo conflicts.
  EXPECT_EQ(store().find_existing("t", std::string("k2"), "same").outcome,
            InsertOutcome::kDuplicate);
  EXPECT_EQ(store().insert(new_capture(photo, "t", "other", "k2")).outcome,
            InsertOutcome::kKeyConflict);
  // Keys and hashes are per tenant.
  EXPECT_EQ(store().insert(new_capture(photo, "u", "same", "k1")).outcome,
            InsertOutcome::kCreated);
  // A failed capture does not absorb a retry.
  auto claimed = store().claim("w", kLease, 3);
  ASSERT_EQ(claimed->id, first.capture->id);
  store().fail(first.capture->id, "w", "processing-failed", "x", {});
  EXPECT_EQ(store().insert(new_capture(photo, "t", "same")).outcome, InsertOutcome::kCreated);
}

TEST_P(StoreSuite, ListsNewestFirstPerTenantWithACursor) {
  std::vector<uint8_t> photo = {1};
  std::vector<std::string> ids;
  for (int i = 0; i < 5; ++i)
    ids.push_back(store().insert(new_capture(photo, "t", "s" + std::to_string(i))).capture->id);
  store().insert(new_capture(photo, "u", "other"));
  auto page = store().list("t", 3, 0);
  ASSERT_EQ(page.size(), 3u);
  EXPECT_EQ(page[0].id, ids[4]);
  EXPECT_EQ(page[2].id, ids[2]);
  auto rest = store().list("t", 3, page.back().seq);
  ASSERT_EQ(rest.size(), 2u);
  EXPECT_EQ(rest[0].id, ids[1]);
  EXPECT_EQ(rest[1].id, ids[0]);
  EXPECT_EQ(store().list("nobody", 3, 0).size(), 0u);
}

TEST_P(StoreSuite, ApiKeysAreRevokedNeverDeleted) {
  EXPECT_FALSE(store().any_key_created());
  store().create_key("ops", "acme", server::sha256_hex("token-1"));
  EXPECT_THROW(store().create_key("ops", "other", server::sha256_hex("token-2")), server::DbError);
  EXPECT_TRUE(store().any_key_created());
  EXPECT_EQ(store().tenant_for_token(server::sha256_hex("token-1")), "acme");
  EXPECT_FALSE(store().tenant_for_token(server::sha256_hex("token-2")));
  auto keys = store().list_keys();
  ASSERT_EQ(keys.size(), 1u);
  EXPECT_EQ(keys[0].name, "ops");
  EXPECT_FALSE(keys[0].revoked_ms);
  EXPECT_TRUE(store().revoke_key("ops"));
  EXPECT_FALSE(store().revoke_key("ops"));
  EXPECT_FALSE(store().tenant_for_token(server::sha256_hex("token-1")));
  EXPECT_TRUE(store().any_key_created());
  EXPECT_TRUE(store().list_keys()[0].revoked_ms);
}

// Several claimants at once, through separate store handles (separate connections, as
// separate server processes would have): every capture is claimed exactly once.
TEST_P(StoreSuite, ConcurrentClaimantsTakeEachCaptureOnce) {
  std::vector<uint8_t> photo = {1};
  const int kCaptures = 40;
  for (int i = 0; i < kCaptures; ++i)
    store().insert(new_capture(photo, "t", "c" + std::to_string(i)));
  std::vector<std::unique_ptr<Store>> handles;
  for (int i = 0; i < 3; ++i) handles.push_back(backend_->open());
  std::mutex mutex;
  std::vector<std::string> claimed;
  std::vector<std::thread> threads;
  for (int h = 0; h < 3; ++h)
    for (int t = 0; t < 2; ++t)
      threads.emplace_back([&, h, t] {
        std::string worker = "w" + std::to_string(h) + "-" + std::to_string(t);
        for (int i = 0; i < kCaptures; ++i) {
          auto c = handles[h]->claim(worker, kLease, 3);
          if (!c) break;
          std::lock_guard<std::mutex> lock(mutex);
          claimed.push_back(c->id);
        }
      });
  for (auto& t : threads) t.join();
  EXPECT_EQ(claimed.size(), size_t(kCaptures));
  EXPECT_EQ(std::set<std::string>(claimed.begin(), claimed.end()).size(), size_t(kCaptures));
}

// Two handles inserting the same photo at once: one capture, the other a duplicate.
TEST_P(StoreSuite, ConcurrentIdenticalUploadsMakeOneCapture) {
  std::vector<uint8_t> photo = {1};
  auto other = backend_->open();
  for (int round = 0; round < 10; ++round) {
    std::string sha = "race-" + std::to_string(round);
    InsertOutcome a{}, b{};
    std::thread ta([&] { a = store().insert(new_capture(photo, "t", sha)).outcome; });
    std::thread tb([&] { b = other->insert(new_capture(photo, "t", sha)).outcome; });
    ta.join();
    tb.join();
    EXPECT_EQ((a == InsertOutcome::kCreated) + (b == InsertOutcome::kCreated), 1) << round;
    EXPECT_EQ((a == InsertOutcome::kDuplicate) + (b == InsertOutcome::kDuplicate), 1) << round;
  }
}

TEST_P(StoreSuite, ReopensAndRefusesANewerSchema) {
  std::vector<uint8_t> photo = {7};
  std::string id = store().insert(new_capture(photo, "t", "kept")).capture->id;
  store_.reset();
  store_ = backend_->open();  // an up-to-date store opens unchanged
  EXPECT_EQ(store().photo(id), photo);
  store_.reset();
  backend_->set_schema_version(backend_->schema_version() + 1);
  EXPECT_THROW(backend_->open(), server::DbError);
}

INSTANTIATE_TEST_SUITE_P(Stores, StoreSuite,
                         ::testing::Values(StoreKind::kSqlite, StoreKind::kPostgres),
                         [](const auto& info) { return store_kind_name(info.param); });

// Recovery at start differs by design. SQLite: one process owns the file, so whatever was
// running lost its worker.
TEST(StoreRecovery, SqliteRequeuesEveryRunningCaptureAndGivesUpOnRepeatCrashers) {
  auto backend = make_backend(StoreKind::kSqlite);
  std::vector<uint8_t> photo = {1};
  std::string a, b, c;
  {
    auto store = backend->open();
    a = store->insert(new_capture(photo, "t", "a")).capture->id;
    b = store->insert(new_capture(photo, "t", "b")).capture->id;
    c = store->insert(new_capture(photo, "t", "c")).capture->id;
    EXPECT_EQ(store->claim("w", kLease, 3)->id, a);  // a crash leaves it running
    // b crashed the server three times already.
    for (int i = 0; i < 3; ++i) {
      EXPECT_EQ(store->claim("w", kLease, 3)->id, b);
      if (i < 2) store->requeue(b, "w");
    }
  }
  auto store = backend->open();
  auto report = store->recover(3);
  EXPECT_EQ(report.requeued_running, 1);
  EXPECT_EQ(report.failed_crashing, 1);
  EXPECT_EQ(report.queued, 2);
  EXPECT_EQ(store->find("t", b)->error_slug, "processing-crashed");
  EXPECT_EQ(store->claim("w", kLease, 3)->id, a);  // oldest first
  EXPECT_EQ(store->claim("w", kLease, 3)->id, c);
}

// PostgreSQL: other servers' workers may hold live leases; a starting server leaves them be
// and only takes back lapsed ones.
TEST(StoreRecovery, PostgresLeavesLiveLeasesAlone) {
  auto backend = make_backend(StoreKind::kPostgres);
  if (!backend) GTEST_SKIP() << skip_reason(StoreKind::kPostgres);
  std::vector<uint8_t> photo = {1};
  auto store = backend->open();
  std::string live = store->insert(new_capture(photo, "t", "live")).capture->id;
  std::string dead = store->insert(new_capture(photo, "t", "dead")).capture->id;
  EXPECT_EQ(store->claim("other-server", kLease, 3)->id, live);
  EXPECT_EQ(store->claim("dead-server", 50, 3)->id, dead);
  std::this_thread::sleep_for(std::chrono::milliseconds(120));
  auto starting = backend->open();
  auto report = starting->recover(3);
  EXPECT_EQ(report.requeued_running, 1);
  EXPECT_EQ(report.queued, 1);
  EXPECT_EQ(starting->find("t", live)->state, proto::CaptureState::kRunning);
  EXPECT_TRUE(starting->complete(live, "other-server", {}, {}, "m", false, std::nullopt));
  EXPECT_EQ(starting->claim("w", kLease, 3)->id, dead);
}

}  // namespace
}  // namespace flashmat::test
