// API keys: missing or wrong keys get 401, captures are private to their key's tenant, and a
// server without keys refuses to listen beyond loopback.
#include "crypto.h"
#include "test_support.h"

namespace flashmat::test {
namespace {

std::string add_key(const std::string& db, const std::string& name, const std::string& tenant) {
  auto store_owner = server::open_store({db});
  server::Store& store = *store_owner;
  std::string token = server::new_api_token();
  store.create_key(name, tenant, server::sha256_hex(token));
  return token;
}

TEST(Auth, KeysAreRequiredOnceOneExistsAndTenantsAreIsolated) {
  TempDir dir;
  std::string db = dir / "auth.db";
  std::string alice = add_key(db, "alice-laptop", "alice");
  std::string bob = add_key(db, "bob", "bob");
  InProcessServer server({}, db);

  auto anonymous = server.client();
  auto r = upload(anonymous, jpeg_photo(1));
  ASSERT_EQ(r->status, 401);
  EXPECT_EQ(problem_slug(r), "unauthorized");
  EXPECT_EQ(r->get_header_value("WWW-Authenticate"), "Bearer realm=\"flashmat\"");
  auto wrong = server.client("fmk_not-a-real-key");
  r = wrong.Get("/v1/captures");
  ASSERT_EQ(r->status, 401);
  EXPECT_NE(r->get_header_value("WWW-Authenticate").find("invalid_token"), std::string::npos);
  auto basic = anonymous.Get("/v1/captures", {{"Authorization", "Basic YWxpY2U6eA=="}});
  EXPECT_EQ(basic->status, 401);
  // Health needs no key.
  EXPECT_EQ(anonymous.Get("/healthz")->status, 200);
  EXPECT_EQ(anonymous.Get("/readyz")->status, 200);

  auto a = server.client(alice);
  auto b = server.client(bob);
  auto up = upload(a, jpeg_photo(2));
  ASSERT_EQ(up->status, 202);
  std::string id = body_json(up)["id"];
  ASSERT_EQ(wait_capture(a, id)["state"], "done");

  // Bob cannot tell Alice's capture from a missing one.
  EXPECT_EQ(b.Get(proto::capture_path(id).c_str())->status, 404);
  EXPECT_EQ(problem_slug(b.Get(proto::capture_path(id).c_str())), "not-found");
  EXPECT_EQ(b.Get(proto::map_path(id, "normal").c_str())->status, 404);
  EXPECT_EQ(b.Get(proto::zip_path(id).c_str())->status, 404);
  EXPECT_EQ(b.Get(proto::render_path(id).c_str())->status, 404);
  EXPECT_EQ(b.Delete(proto::capture_path(id).c_str())->status, 404);
  EXPECT_TRUE(body_json(b.Get("/v1/captures"))["items"].empty());
  // The same photo from Bob is Bob's own capture, not a duplicate of Alice's.
  auto bob_up = upload(b, jpeg_photo(2));
  EXPECT_EQ(bob_up->status, 202);
  EXPECT_NE(body_json(bob_up)["id"], id);

  EXPECT_EQ(a.Get(proto::capture_path(id).c_str())->status, 200);
  EXPECT_EQ(body_json(a.Get("/v1/captures"))["items"].size(), 1u);
  EXPECT_EQ(a.Get(proto::map_path(id, "normal").c_str())->status, 200);

  // A revoked key stops working at once.
  server::open_store({db})->revoke_key("bob");
  EXPECT_EQ(b.Get("/v1/captures")->status, 401);
}

TEST(Auth, LoopbackAutoStaysKeyedWhenTheLastKeyIsRevoked) {
  // Behind nginx the server listens on loopback with the default --auth auto; revoking every
  // key must lock it, not make it anonymous.
  TempDir dir;
  std::string db = dir / "revoked.db";
  std::string token = add_key(db, "only", "only");
  InProcessServer server({}, db);
  auto keyed = server.client(token);
  EXPECT_EQ(keyed.Get("/v1/captures")->status, 200);
  server::open_store({db})->revoke_key("only");
  auto anonymous = server.client();
  auto up = upload(anonymous, jpeg_photo(5));
  ASSERT_TRUE(up);
  EXPECT_EQ(up->status, 401) << up->body;
  EXPECT_EQ(problem_slug(up), "unauthorized");
  EXPECT_EQ(anonymous.Get("/v1/captures")->status, 401);
  EXPECT_EQ(keyed.Get("/v1/captures")->status, 401);  // the revoked key itself
  // A restart reads the same store: still keyed.
  InProcessServer restarted({}, db);
  EXPECT_EQ(restarted.client().Get("/v1/captures")->status, 401);
  // A new key works again.
  std::string fresh = add_key(db, "fresh", "only");
  EXPECT_EQ(restarted.client(fresh).Get("/v1/captures")->status, 200);
}

TEST(Auth, StoredKeysAreHashesNotTokens) {
  TempDir dir;
  std::string db = dir / "keys.db";
  std::string token = add_key(db, "ci", "ci");
  EXPECT_EQ(token.rfind("fmk_", 0), 0u);
  std::string file = read_file(db);
  EXPECT_EQ(file.find(token), std::string::npos);
  EXPECT_NE(file.find(server::sha256_hex(token)), std::string::npos);
}

TEST(Auth, RefusesNonLoopbackWithoutKeysUnlessForced) {
  TempDir dir;
  server::ServiceConfig config;
  config.host = "0.0.0.0";
  config.port = 0;
  config.db_path = dir / "bind.db";
  config.workers = 1;
  {
    server::Service service(config, server::make_fake_engine({}), [](const json&) {});
    EXPECT_THROW(service.bind(), std::runtime_error);
  }
  config.force_insecure_bind = true;
  {
    server::Service service(config, server::make_fake_engine({}), [](const json&) {});
    EXPECT_GT(service.bind(), 0);
  }
  config.force_insecure_bind = false;
  add_key(config.db_path, "ops", "ops");
  {
    server::Service service(config, server::make_fake_engine({}), [](const json&) {});
    EXPECT_GT(service.bind(), 0);  // keys exist: fine
  }
}

TEST(Auth, ChunkedUploadIsRefusedForItsFramingBeforeItsKey) {
  TempDir dir;
  std::string db = dir / "chunked.db";
  add_key(db, "k", "k");
  InProcessServer server({}, db);
  auto c = server.client();  // no key
  std::string photo = jpeg_photo(4);
  auto r = chunked_upload(c, photo);
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 411) << r->body;
  EXPECT_EQ(problem_slug(r), "length-required");
  // Without chunking, the missing key is what is refused.
  EXPECT_EQ(upload(c, photo)->status, 401);
}

TEST(Auth, PublicBindStaysKeyedWhenEveryKeyIsRevoked) {
  TempDir dir;
  server::ServiceConfig config;
  config.host = "0.0.0.0";  // allowed because a key exists
  config.port = 0;
  config.db_path = dir / "public.db";
  config.workers = 1;
  std::string token = add_key(config.db_path, "ops", "ops");
  server::Service service(config, server::make_fake_engine({}), [](const json&) {});
  int port = service.bind();
  std::thread serving([&] { service.serve(); });
  if (service.wait_until_serving(10000)) {  // (no ASSERT: the thread must be joined)
    httplib::Client c("127.0.0.1", port);
    c.set_read_timeout(30, 0);
    c.set_bearer_token_auth(token);
    EXPECT_EQ(c.Get("/v1/captures")->status, 200);
    server::open_store({config.db_path})->revoke_key("ops");
    httplib::Client anonymous("127.0.0.1", port);
    auto r = anonymous.Get("/v1/captures");
    EXPECT_TRUE(r && r->status == 401) << (r ? r->body : "no response");  // not anonymous
  } else {
    ADD_FAILURE() << "server did not start";
  }
  service.stop();
  serving.join();
  service.drain();
}

TEST(Auth, NoneModeIgnoresKeys) {
  TempDir dir;
  std::string db = dir / "none.db";
  add_key(db, "k", "k");
  ServerSetup setup;
  setup.config.auth = server::AuthMode::kNone;
  InProcessServer server(setup, db);
  auto c = server.client();
  EXPECT_EQ(upload(c, jpeg_photo(3))->status, 202);
}

}  // namespace
}  // namespace flashmat::test
