// CORS (cors.h) against a real server on loopback: off by default, allowed origins echoed on
// every answer (errors too, so a page can read the problem), preflights answered with what a
// page may send, other origins left without the headers a browser needs.
#include <gtest/gtest.h>

#include "http/cors.h"
#include "test_support.h"

namespace flashmat::test {
namespace {

const std::string kApp = "https://app.example";

ServerSetup cors_server(std::vector<std::string> origins) {
  ServerSetup setup;
  setup.config.cors_origins = std::move(origins);
  return setup;
}

std::string header_of(const RawResponse& r, const std::string& name) {
  const std::string key = "\r\n" + name + ": ";
  size_t at = r.text.find(key);
  if (at == std::string::npos) return "";
  at += key.size();
  return r.text.substr(at, r.text.find("\r\n", at) - at);
}

RawResponse get_with_origin(int port, const std::string& path, const std::string& origin) {
  return raw_request(port, "GET " + path + " HTTP/1.1\r\nHost: a\r\nOrigin: " + origin +
                               "\r\nConnection: close\r\n\r\n");
}

TEST(Cors, OffByDefault) {
  InProcessServer server;
  RawResponse r = get_with_origin(server.port(), "/healthz", kApp);
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(header_of(r, "Access-Control-Allow-Origin"), "");
}

TEST(Cors, AllowedOriginsAreEchoedOthersAreNot) {
  InProcessServer server(cors_server({kApp, "http://localhost:5173"}));
  RawResponse ok = get_with_origin(server.port(), "/healthz", kApp);
  EXPECT_EQ(header_of(ok, "Access-Control-Allow-Origin"), kApp);
  EXPECT_EQ(header_of(ok, "Vary"), "Origin");
  EXPECT_NE(header_of(ok, "Access-Control-Expose-Headers").find("Location"), std::string::npos);
  RawResponse other = get_with_origin(server.port(), "/healthz", "https://evil.example");
  EXPECT_EQ(other.status, 200);
  EXPECT_EQ(header_of(other, "Access-Control-Allow-Origin"), "");
  // Errors carry the headers too, so the page can show the problem.
  RawResponse missing = get_with_origin(server.port(), "/v1/captures/nope", kApp);
  EXPECT_EQ(missing.status, 404);
  EXPECT_EQ(header_of(missing, "Access-Control-Allow-Origin"), kApp);
  EXPECT_NE(missing.text.find("application/problem+json"), std::string::npos);
}

TEST(Cors, PreflightsAnswerWhatAPageMaySend) {
  InProcessServer server(cors_server({kApp}));
  RawResponse r = raw_request(server.port(),
                              "OPTIONS /v1/captures HTTP/1.1\r\nHost: a\r\nOrigin: " + kApp +
                                  "\r\nAccess-Control-Request-Method: POST\r\n"
                                  "Access-Control-Request-Headers: authorization, content-type\r\n"
                                  "Connection: close\r\n\r\n");
  EXPECT_EQ(r.status, 204) << r.text;
  EXPECT_EQ(header_of(r, "Access-Control-Allow-Origin"), kApp);
  EXPECT_NE(header_of(r, "Access-Control-Allow-Methods").find("POST"), std::string::npos);
  EXPECT_NE(header_of(r, "Access-Control-Allow-Headers").find("Authorization"), std::string::npos);
  EXPECT_NE(header_of(r, "Access-Control-Allow-Headers").find("Idempotency-Key"), std::string::npos);
  EXPECT_EQ(header_of(r, "Access-Control-Max-Age"), "600");
  EXPECT_EQ(header_of(r, "Access-Control-Allow-Credentials"), "");
  // A preflight from another origin learns nothing it could use.
  RawResponse evil = raw_request(server.port(),
                                 "OPTIONS /v1/captures HTTP/1.1\r\nHost: a\r\n"
                                 "Origin: https://evil.example\r\n"
                                 "Access-Control-Request-Method: POST\r\nConnection: close\r\n\r\n");
  EXPECT_EQ(evil.status, 204);
  EXPECT_EQ(header_of(evil, "Access-Control-Allow-Origin"), "");
  EXPECT_EQ(header_of(evil, "Access-Control-Allow-Methods"), "");
  // Plain OPTIONS: the methods of the path; an unknown path is a 404 problem.
  RawResponse plain = raw_request(server.port(), "OPTIONS /v1/captures/abc HTTP/1.1\r\nHost: a\r\n"
                                                 "Connection: close\r\n\r\n");
  EXPECT_EQ(plain.status, 204);
  EXPECT_NE(header_of(plain, "Allow").find("DELETE"), std::string::npos);
  RawResponse none = raw_request(server.port(), "OPTIONS /nowhere HTTP/1.1\r\nHost: a\r\n"
                                                "Connection: close\r\n\r\n");
  EXPECT_EQ(none.status, 404);
}

TEST(Cors, AnyOriginWithAStar) {
  InProcessServer server(cors_server({"*"}));
  RawResponse r = get_with_origin(server.port(), "/healthz", "https://anything.example");
  EXPECT_EQ(header_of(r, "Access-Control-Allow-Origin"), "*");
}

TEST(Cors, OriginListsAreChecked) {
  EXPECT_EQ(server::parse_cors_origins("https://a.example, http://b:8000"),
            (std::vector<std::string>{"https://a.example", "http://b:8000"}));
  EXPECT_EQ(server::parse_cors_origins("*"), std::vector<std::string>{"*"});
  EXPECT_TRUE(server::parse_cors_origins("").empty());
  for (const char* bad : {"a.example", "https://a.example/", "https://a.example/app", "*,https://a",
                          "ftp://a"})
    EXPECT_THROW(server::parse_cors_origins(bad), std::invalid_argument) << bad;
}

}  // namespace
}  // namespace flashmat::test
