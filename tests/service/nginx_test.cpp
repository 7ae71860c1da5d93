// deploy/nginx/flashmat.conf as shipped, in a real nginx in front of a real server: the
// config is rewritten only where a test must (loopback ports, a throw-away certificate), then
// checked with `nginx -t` and served. HTTPS proxying end to end, the HTTP redirect, the body
// and rate limits, and nginx's own refusals (also for /metrics from outside, a down and a
// hung server) as problem+json of documented types.
#include <regex>
#include <tuple>

#include "test_support.h"

namespace flashmat::test {
namespace {

constexpr const char* kNginx = "/usr/sbin/nginx";
constexpr const char* kOpenssl = "/usr/bin/openssl";

// A new TCP socket bound to a free loopback port: {fd, port}; port 0 when that failed.
std::pair<int, int> bind_loopback() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof addr;
  if (fd < 0 || bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) != 0 ||
      getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len) != 0)
    return {fd, 0};
  return {fd, ntohs(addr.sin_port)};
}

// Free loopback ports for nginx's config: all bound at once (so they differ), read, released.
std::vector<int> free_ports(size_t count) {
  std::vector<int> fds, ports;
  for (size_t k = 0; k < count; ++k) {
    const auto [fd, port] = bind_loopback();
    fds.push_back(fd);
    if (port != 0) ports.push_back(port);
  }
  for (int fd : fds) close(fd);
  if (ports.size() != count) throw std::runtime_error("no free loopback ports");
  return ports;
}

// Replaces the one occurrence of `from`; throws if it is missing, so a reshaped config fails
// the test instead of silently serving something else.
void replace_once(std::string& text, const std::string& from, const std::string& to) {
  const size_t at = text.find(from);
  if (at == std::string::npos) throw std::runtime_error("deploy config lacks '" + from + "'");
  text.replace(at, from.size(), to);
}

// A loopback port that takes connections (the kernel completes them) and never answers: a
// hung server.
class SilentListener {
 public:
  SilentListener() {
    std::tie(fd_, port_) = bind_loopback();
    if (port_ == 0 || listen(fd_, 16) != 0) throw std::runtime_error("cannot listen on loopback");
  }
  ~SilentListener() { close(fd_); }
  int port() const { return port_; }

 private:
  int fd_ = -1, port_ = 0;
};

// One more rewrite of the shipped config, for a test that needs it: from -> to.
using ConfigEdit = std::pair<std::string, std::string>;

// The shipped config in a throw-away nginx, proxying to `upstream_port`.
class Nginx {
 public:
  Nginx(const TempDir& dir, int upstream_port, const std::vector<ConfigEdit>& edits = {})
      : dir_(dir) {
    for (const char* tool : {kNginx, kOpenssl}) {
      if (!fsys::exists(tool))
        throw std::runtime_error(std::string(tool) + " missing: run deploy/install-deps.sh");
    }
    const std::string key = dir / "key.pem", cert = dir / "cert.pem";
    ProcessResult made = run_process(
        {kOpenssl, "req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1",
         "-nodes", "-subj", "/CN=127.0.0.1", "-days", "1", "-keyout", key, "-out", cert},
        dir);
    if (made.code != 0) throw std::runtime_error("openssl req failed: " + made.err);

    const std::vector<int> ports = free_ports(2);
    http_port_ = ports[0];
    https_port_ = ports[1];
    std::string site = read_file(std::string(FLASHMAT_SOURCE_DIR) + "/deploy/nginx/flashmat.conf");
    replace_once(site, "server 127.0.0.1:8080;",
                 "server 127.0.0.1:" + std::to_string(upstream_port) + ";");
    replace_once(site, "listen 80;", "listen 127.0.0.1:" + std::to_string(http_port_) + ";");
    replace_once(site, "listen 443 ssl http2;",
                 "listen 127.0.0.1:" + std::to_string(https_port_) + " ssl http2;");
    replace_once(site, "/etc/ssl/flashmat/fullchain.pem", cert);
    replace_once(site, "/etc/ssl/flashmat/privkey.pem", key);
    for (const auto& [from, to] : edits) replace_once(site, from, to);
    write_file(dir / "site.conf", site);

    // What /etc/nginx/nginx.conf would give, with every path inside the test folder. As root
    // the workers would drop to nobody, who cannot write the (0700) folder: keep root there.
    std::string main = geteuid() == 0 ? "user root;\n" : "";
    main += "worker_processes 1;\ndaemon off;\npid " + dir / "nginx.pid" +
            ";\nevents { worker_connections 64; }\nhttp {\n  access_log " + dir / "access.log" +
            ";\n";
    for (const char* temp : {"client_body", "proxy", "fastcgi", "uwsgi", "scgi"})
      main +=
          std::string("  ") + temp + "_temp_path " + dir / (std::string(temp) + "_temp") + ";\n";
    main += "  include " + dir / "site.conf" + ";\n}\n";
    conf_ = dir / "nginx.conf";
    write_file(conf_, main);
  }

  // `nginx -t` on the config: its exit code and what it said.
  ProcessResult check() const {
    return run_process({kNginx, "-t", "-e", dir_ / "error.log", "-c", conf_}, dir_);
  }

  // Starts nginx in the foreground and waits (bounded) until HTTPS answers.
  void start() {
    process_ = std::make_unique<Process>(
        std::vector<std::string>{kNginx, "-e", dir_ / "error.log", "-c", conf_}, dir_ / "nginx.out",
        dir_ / "nginx.err");
    const bool up = wait_for([&] {
      if (!process_->running()) return true;
      auto c = https();
      return static_cast<bool>(c.Get("/healthz"));
    });
    if (!up || !process_->running())
      throw std::runtime_error("nginx did not start: " + read_file(dir_ / "nginx.err") +
                               read_file(dir_ / "error.log"));
  }

  ~Nginx() {
    if (process_) {
      process_->signal(SIGQUIT);  // graceful stop: the master takes its workers along
      process_->wait(std::chrono::seconds(10));
    }
  }

  // A client of the TLS front (the certificate is self-signed, so not verified).
  httplib::Client https() const {
    httplib::Client c("https://127.0.0.1:" + std::to_string(https_port_));
    c.enable_server_certificate_verification(false);
    c.set_connection_timeout(5, 0);
    c.set_read_timeout(30, 0);
    c.set_write_timeout(30, 0);
    return c;
  }
  int http_port() const { return http_port_; }

 private:
  const TempDir& dir_;
  std::string conf_;
  int http_port_ = 0, https_port_ = 0;
  std::unique_ptr<Process> process_;
};

// A problem+json answer of type `slug` that names the edge's request id.
void expect_problem(const httplib::Result& r, int status, const std::string& slug) {
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, status);
  EXPECT_EQ(r->get_header_value("Content-Type"), "application/problem+json");
  const json body = json::parse(r->body);
  EXPECT_EQ(body["type"], proto::problem_type(slug));
  EXPECT_EQ(body["status"], status);
  EXPECT_FALSE(body.value("title", "").empty());
  const std::string id = body.value("request_id", "");
  EXPECT_TRUE(std::regex_match(id, std::regex("[0-9a-f]{32}"))) << id;
  EXPECT_EQ(r->get_header_value("X-Request-Id"), id);
  // The slug and status are documented where clients look them up.
  EXPECT_NE(proto::openapi_yaml().find(slug + " " + std::to_string(status)), std::string::npos)
      << slug;
}

// nginx started in front of an in-process server; each test has its own (fresh rate zones).
class NginxFront : public ::testing::Test {
 protected:
  NginxFront() : server(std::make_unique<InProcessServer>()), nginx(dir, server->port()) {
    nginx.start();
  }
  TempDir dir;
  std::unique_ptr<InProcessServer> server;
  Nginx nginx;
};

TEST_F(NginxFront, ConfigPassesNginxCheck) {
  const ProcessResult r = nginx.check();
  EXPECT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("test is successful"), std::string::npos) << r.err;
}

TEST_F(NginxFront, ProxiesTheApiOverHttpsEndToEnd) {
  auto c = nginx.https();

  auto r = upload(c, jpeg_photo(11));
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 202) << r->body;
  // The server kept the id nginx gave the request.
  EXPECT_TRUE(std::regex_match(r->get_header_value("X-Request-Id"), std::regex("[0-9a-f]{32}")));
  const std::string id = body_json(r)["id"];
  // nginx turns a chunked upload into a Content-Length one, which the server requires.
  auto chunked = chunked_upload(c, jpeg_photo(12));
  ASSERT_TRUE(chunked);
  EXPECT_EQ(chunked->status, 202) << chunked->body;

  // Poll gently: the API zone allows 20 requests/s.
  json capture;
  ASSERT_TRUE(wait_for(
      [&] {
        std::this_thread::sleep_for(std::chrono::milliseconds(100));
        auto g = c.Get(proto::capture_path(id).c_str());
        if (!g || g->status != 200) return false;
        capture = json::parse(g->body);
        return capture["state"] == "done";
      },
      std::chrono::seconds(30)))
      << capture.dump();
  auto map = c.Get(proto::map_path(id, "normal").c_str());
  ASSERT_TRUE(map);
  EXPECT_EQ(map->status, 200);
  EXPECT_EQ(map->get_header_value("Content-Type"), "image/png");
  EXPECT_FALSE(decode(map->body).empty());
  // The server's own problems pass through unchanged.
  auto missing = c.Get(proto::capture_path("0123456789abcdef0123456789abcdef").c_str());
  ASSERT_TRUE(missing);
  EXPECT_EQ(missing->status, 404);
  EXPECT_EQ(problem_slug(missing), "not-found");
  EXPECT_EQ(c.Get("/metrics")->status, 200);  // 127.0.0.1 may scrape
  EXPECT_EQ(c.Get("/readyz")->status, 200);
  expect_problem(c.Get("/admin"), 404, "not-found");  // outside the API: nginx answers
  // The web app goes through too: / redirects to the page, the page and its files load.
  auto root = c.Get("/");
  ASSERT_TRUE(root);
  EXPECT_EQ(root->status, 302);
  EXPECT_EQ(root->get_header_value("Location"), "/app");
  auto page = c.Get("/app");
  ASSERT_TRUE(page);
  EXPECT_EQ(page->status, 200);
  EXPECT_NE(page->body.find("/app/app.js"), std::string::npos);
  auto script = c.Get("/app/viewer.js");
  ASSERT_TRUE(script);
  EXPECT_EQ(script->status, 200);
  EXPECT_EQ(script->get_header_value("Content-Type"), "text/javascript; charset=utf-8");
}

TEST_F(NginxFront, PlainHttpRedirectsToHttps) {
  const RawResponse r =
      raw_request(nginx.http_port(),
                  "GET /v1/captures HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n");
  EXPECT_EQ(r.status, 308) << r.text;
  EXPECT_NE(r.text.find("Location: https://127.0.0.1/v1/captures"), std::string::npos) << r.text;
}

TEST_F(NginxFront, RefusesOversizedUploadsAndFastClientsAsProblems) {
  auto c = nginx.https();
  // Over the 25 MiB that server and proxy share: refused at the edge.
  expect_problem(upload(c, std::string(26u << 20, 'x')), 413, "payload-too-large");

  // Uploads: 2/s with a burst of 10. Empty bodies, refused by the server at once (400), still
  // count; a client this fast meets the limit within a few more than the burst.
  std::optional<httplib::Result> limited;
  int accepted = 0;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  for (int i = 0; i < 40 && std::chrono::steady_clock::now() < deadline; ++i) {
    auto r = upload(c, "");
    ASSERT_TRUE(r);
    if (r->status == 429) {
      limited.emplace(std::move(r));
      break;
    }
    EXPECT_EQ(problem_slug(r), "empty-input");  // from the server
    ++accepted;
  }
  ASSERT_TRUE(limited.has_value()) << "no 429 after " << accepted << " uploads";
  EXPECT_GE(accepted, 10);  // the burst went through
  expect_problem(*limited, 429, "rate-limited");
  EXPECT_EQ((*limited)->get_header_value("Retry-After"), "1");
  EXPECT_EQ(c.Get("/healthz")->status, 200);  // reads have their own, larger allowance
}

TEST_F(NginxFront, AnswersForADownServerWithARetryableProblem) {
  server.reset();  // nothing listens upstream now
  auto c = nginx.https();
  auto r = c.Get(proto::captures_path().c_str());
  expect_problem(r, 502, "upstream-unavailable");
  EXPECT_EQ(r->get_header_value("Retry-After"), "5");
}

// The scrapers' allow list without loopback: a client from 127.0.0.1 then stands for one
// from outside.
TEST(NginxEdge, KeepsMetricsInternalWithAProblem) {
  TempDir dir;
  InProcessServer server;
  Nginx nginx(dir, server.port(), {{"        allow 127.0.0.1;\n", ""}});
  nginx.start();
  auto c = nginx.https();
  expect_problem(c.Get("/metrics"), 403, "forbidden");
  EXPECT_EQ(c.Get("/healthz")->status, 200);  // only /metrics is kept in
}

// A server that takes the connection and never answers: nginx gives up after its read
// timeout (60 s shipped, 1 s here) with a retryable problem distinct from a down server's.
TEST(NginxEdge, AnswersAHungServerWithATimeoutProblem) {
  TempDir dir;
  SilentListener hung;
  Nginx nginx(dir, hung.port(), {{"proxy_read_timeout 60s;", "proxy_read_timeout 1s;"}});
  nginx.start();
  auto c = nginx.https();
  auto r = c.Get(proto::captures_path().c_str());
  expect_problem(r, 504, "upstream-timeout");
  EXPECT_EQ(r->get_header_value("Retry-After"), "5");
}

}  // namespace
}  // namespace flashmat::test
