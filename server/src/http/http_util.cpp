// Small HTTP helpers shared by the route files: JSON and problem responses, conditional GETs,
// query checks, and closing a connection whose request body was never read.
#include "http/service_impl.h"

namespace flashmat::server {

// Answers with the response already in `res` and then closes the connection. A request
// refused before its body was read leaves that body on the socket; cpp-httplib 0.11.4 would
// parse it as the next request. It closes a connection only when writing a response fails, so
// the body goes out through a content provider that reports failure once it has written all.
void close_after_response(httplib::Response& res) {
  auto body = std::make_shared<std::string>(std::move(res.body));
  std::string type = res.get_header_value("Content-Type");
  res.body.clear();
  res.headers.erase("Content-Type");
  res.set_header("Connection", "close");
  res.set_content_provider(body->size(), type,
                           [body](size_t offset, size_t length, httplib::DataSink& sink) {
                             sink.write(body->data() + offset, length);
                             return false;
                           });
}

// Invalid UTF-8 that slipped into a string becomes U+FFFD instead of an exception (a 500).
std::string dump_json(const nlohmann::json& body) {
  return body.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

void send_json(httplib::Response& res, int status, const nlohmann::json& body) {
  res.status = status;
  res.set_content(dump_json(body), "application/json");
}

ApiError chunked_body_refusal() {
  return ApiError("length-required",
                  "chunked request bodies are not accepted; send the photo with a "
                  "Content-Length header");
}

ApiError too_large_refusal(const std::string& declared_length, size_t limit) {
  return ApiError("payload-too-large", "the upload is " + declared_length +
                                           " bytes; the limit is " + std::to_string(limit));
}

std::string header(const httplib::Request& req, const char* name) {
  return req.get_header_value(name);
}

bool not_modified(const httplib::Request& req, const std::string& etag) {
  std::string inm = header(req, "If-None-Match");
  if (inm.empty()) return false;
  if (inm == "*") return true;
  size_t pos = 0;
  while (pos < inm.size()) {
    size_t comma = inm.find(',', pos);
    std::string tag = inm.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    while (!tag.empty() && tag.front() == ' ') tag.erase(tag.begin());
    while (!tag.empty() && tag.back() == ' ') tag.pop_back();
    if (tag.rfind("W/", 0) == 0) tag = tag.substr(2);
    if (tag == etag) return true;
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  return false;
}

void check_query(const httplib::Request& req, const std::vector<std::string>& allowed) {
  for (const auto& [name, value] : req.params) {
    bool ok = false;
    for (const auto& a : allowed) ok = ok || name == a;
    if (!ok)
      throw ApiError("invalid-parameter", "query parameter '" + printable(name) + "' is not known",
                     printable(name));
    // The same rule as uploads (proto/src/params.cpp): a repeat is ambiguous, not "the first".
    if (req.params.count(name) > 1)
      throw ApiError("invalid-parameter",
                     "query parameter '" + printable(name) + "' is given more than once",
                     printable(name));
  }
}

void Service::Impl::write_problem(httplib::Response& res, const ApiError& error,
                                  const std::string& instance) const {
  const ProblemDef& def = problem_def(error.slug());
  proto::Problem p;
  p.type = proto::problem_type(def.slug);
  p.title = def.title;
  p.status = def.status;
  p.detail = error.detail();
  p.instance = printable(instance);
  p.request_id = request_context().request_id;
  p.parameter = error.parameter();
  res.status = def.status;
  for (const auto& [name, value] : error.headers()) res.set_header(name, value);
  res.set_content(dump_json(nlohmann::json(p)), "application/problem+json");
}

}  // namespace flashmat::server
