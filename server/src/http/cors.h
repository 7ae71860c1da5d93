// Private to the service: Cross-Origin Resource Sharing for web pages served elsewhere (a web
// app on another origin fetching maps and uploading photos). Off unless the operator lists
// the allowed origins (--cors-origins); "*" allows any. No cookies are involved (API keys are
// bearer tokens a page sends itself), so credentials are never allowed.
// Thread safety: the policy is immutable after parsing; the functions only read it.
#pragma once

#include <httplib.h>

#include <string>
#include <vector>

namespace flashmat::server {

// Parses "*" or a comma-separated list of origins ("https://app.example", "http://host:8000");
// throws std::invalid_argument naming a malformed entry (a path, a trailing slash, no scheme).
std::vector<std::string> parse_cors_origins(const std::string& text);

// The Access-Control-Allow-Origin value for a request's Origin, or "" when it is not allowed.
std::string allowed_origin(const std::vector<std::string>& allowed, const std::string& origin);

// On any response: the CORS headers, when the request's origin is allowed.
void add_cors_headers(const std::vector<std::string>& allowed, const httplib::Request& req,
                      httplib::Response& res);

// Answers OPTIONS for a path whose routes accept `methods`: 204 with Allow and, for an allowed
// origin's preflight, what it may send.
void answer_options(const std::vector<std::string>& allowed,
                    const std::vector<std::string>& methods, const httplib::Request& req,
                    httplib::Response& res);

}  // namespace flashmat::server
