#include "http/cors.h"

#include <algorithm>
#include <stdexcept>

namespace flashmat::server {
namespace {

constexpr const char* kAllowHeaders =
    "Authorization, Content-Type, Idempotency-Key, If-None-Match, X-Request-Id";
constexpr const char* kExposeHeaders =
    "Location, ETag, Retry-After, X-Request-Id, Idempotent-Replayed, Content-Disposition";
constexpr const char* kMaxAgeSeconds = "600";

std::string trim(const std::string& s) {
  size_t a = s.find_first_not_of(" \t"), b = s.find_last_not_of(" \t");
  return a == std::string::npos ? "" : s.substr(a, b - a + 1);
}

bool valid_origin(const std::string& o) {
  for (const char* scheme : {"http://", "https://"}) {
    const std::string s = scheme;
    if (o.rfind(s, 0) != 0) continue;
    const std::string host = o.substr(s.size());
    return !host.empty() && host.find_first_of("/?#@ ") == std::string::npos;
  }
  return false;
}

}  // namespace

std::vector<std::string> parse_cors_origins(const std::string& text) {
  std::vector<std::string> out;
  size_t start = 0;
  while (start <= text.size()) {
    size_t end = text.find(',', start);
    if (end == std::string::npos) end = text.size();
    std::string o = trim(text.substr(start, end - start));
    if (!o.empty()) {
      if (o != "*" && !valid_origin(o))
        throw std::invalid_argument("'" + o +
                                    "' is not an origin (scheme://host[:port], no path), or *");
      out.push_back(o);
    }
    start = end + 1;
  }
  if (std::find(out.begin(), out.end(), "*") != out.end() && out.size() > 1)
    throw std::invalid_argument("'*' allows every origin; list origins or give '*' alone");
  return out;
}

std::string allowed_origin(const std::vector<std::string>& allowed, const std::string& origin) {
  if (allowed.empty() || origin.empty()) return "";
  if (allowed.front() == "*") return "*";
  return std::find(allowed.begin(), allowed.end(), origin) != allowed.end() ? origin : "";
}

void add_cors_headers(const std::vector<std::string>& allowed, const httplib::Request& req,
                      httplib::Response& res) {
  if (allowed.empty()) return;
  // Caches must keep answers for different origins apart.
  if (allowed.front() != "*") res.set_header("Vary", "Origin");
  std::string value = allowed_origin(allowed, req.get_header_value("Origin"));
  if (value.empty()) return;
  res.set_header("Access-Control-Allow-Origin", value);
  res.set_header("Access-Control-Expose-Headers", kExposeHeaders);
}

void answer_options(const std::vector<std::string>& allowed,
                    const std::vector<std::string>& methods, const httplib::Request& req,
                    httplib::Response& res) {
  std::string list;
  for (const auto& m : methods) list += (list.empty() ? "" : ", ") + m;
  res.status = 204;
  res.set_header("Allow", list);
  if (allowed_origin(allowed, req.get_header_value("Origin")).empty() ||
      !req.has_header("Access-Control-Request-Method"))
    return;
  res.set_header("Access-Control-Allow-Methods", list);
  res.set_header("Access-Control-Allow-Headers", kAllowHeaders);
  res.set_header("Access-Control-Max-Age", kMaxAgeSeconds);
}

}  // namespace flashmat::server
