#include "http/problem.h"

namespace flashmat::server {

const std::vector<ProblemDef>& problem_defs() {
  static const std::vector<ProblemDef> defs = {
      {"bad-request", 400, "Malformed request"},
      {"invalid-parameter", 400, "Invalid parameter"},
      {"empty-input", 400, "Empty photo"},
      {"unauthorized", 401, "Missing or invalid API key"},
      {"not-found", 404, "Not found"},
      {"method-not-allowed", 405, "Method not allowed"},
      {"request-timeout", 408, "Request timed out"},
      {"capture-not-ready", 409, "Capture not finished"},
      {"capture-failed", 409, "Capture failed"},
      {"length-required", 411, "Content-Length required"},
      {"payload-too-large", 413, "Upload too large"},
      {"uri-too-long", 414, "URI too long"},
      {"unsupported-media-type", 415, "Unsupported media type"},
      {"unsupported-content-encoding", 415, "Unsupported content encoding"},
      {"header-fields-too-large", 431, "Request header fields too large"},
      {"not-an-image", 415, "Not an image"},
      {"corrupt-image", 422, "Corrupt image"},
      {"image-too-large", 422, "Image too large"},
      {"image-too-small", 422, "Image too small"},
      {"invalid-argument", 422, "Invalid photo parameters"},
      {"unsupported", 422, "Unsupported request"},
      {"idempotency-key-reused", 422, "Idempotency key reused"},
      {"internal", 500, "Internal server error"},
      {"insufficient-storage", 507, "Storage full"},
      {"processing-failed", 500, "Processing failed"},
      {"processing-crashed", 500, "Processing crashed"},
      {"queue-full", 503, "Capture queue full"},
      {"shutting-down", 503, "Server shutting down"},
      {"overloaded", 503, "Server overloaded"},
      {"store-unavailable", 503, "Database unavailable"},
      {"not-ready", 503, "Not ready"},
  };
  return defs;
}

const ProblemDef& problem_def(const std::string& slug) {
  for (const auto& d : problem_defs())
    if (slug == d.slug) return d;
  return problem_def("internal");
}

std::string slug_for_status(int status) {
  switch (status) {
    case 400:
      return "bad-request";
    case 401:
      return "unauthorized";
    case 404:
      return "not-found";
    case 405:
      return "method-not-allowed";
    case 408:
      return "request-timeout";
    case 411:
      return "length-required";
    case 413:
      return "payload-too-large";
    case 414:
      return "uri-too-long";
    case 415:
      return "unsupported-media-type";
    case 503:
      return "not-ready";
    default:
      return status < 500 ? "bad-request" : "internal";
  }
}

ApiError problem_for(const Error& error) {
  switch (error.code()) {
    case ErrorCode::kInvalidArgument: {
      // proto's parameter errors read "parameter 'name' ...": surface the name.
      std::string what = error.what();
      std::optional<std::string> parameter;
      const std::string prefix = "parameter '";
      if (what.compare(0, prefix.size(), prefix) == 0) {
        auto end = what.find('\'', prefix.size());
        if (end != std::string::npos) {
          parameter = what.substr(prefix.size(), end - prefix.size());
          return ApiError("invalid-parameter", what, parameter);
        }
      }
      return ApiError("invalid-argument", what);
    }
    case ErrorCode::kIoError:
    case ErrorCode::kBadWeights:
      return ApiError("internal", "the server failed to process the request");
    default:
      return ApiError(error_code_name(error.code()), error.what());
  }
}

}  // namespace flashmat::server
