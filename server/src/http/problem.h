// Problem details (RFC 9457) for every error the API returns. Each problem type has a stable
// slug, an HTTP status and a title; handlers throw ApiError and the HTTP layer writes it as
// application/problem+json with the request id. flashmat::Error codes from the core map onto
// the same table (problem_for), so a photo refused at upload and a capture that failed later
// report the same type.
#pragma once

#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "flashmat/base/error.h"

namespace flashmat::server {

struct ProblemDef {
  const char* slug;
  int status;
  const char* title;
};

// Every problem type the service emits (openapi.yaml lists the same).
const std::vector<ProblemDef>& problem_defs();
// The definition for a slug; "internal" for an unknown one.
const ProblemDef& problem_def(const std::string& slug);
// Generic slug for an HTTP status (for errors raised inside cpp-httplib, e.g. no route).
std::string slug_for_status(int status);

class ApiError : public std::runtime_error {
 public:
  ApiError(std::string slug, std::string detail, std::optional<std::string> parameter = {})
      : std::runtime_error(detail),
        slug_(std::move(slug)),
        detail_(std::move(detail)),
        parameter_(std::move(parameter)) {}

  ApiError& header(std::string name, std::string value) {
    headers_.emplace_back(std::move(name), std::move(value));
    return *this;
  }

  const std::string& slug() const { return slug_; }
  const std::string& detail() const { return detail_; }
  const std::optional<std::string>& parameter() const { return parameter_; }
  const std::vector<std::pair<std::string, std::string>>& headers() const { return headers_; }
  int status() const { return problem_def(slug_).status; }

 private:
  std::string slug_, detail_;
  std::optional<std::string> parameter_;
  std::vector<std::pair<std::string, std::string>> headers_;
};

// A user-input error from the core as an API problem. kIoError and kBadWeights are the
// server's own faults: they become "internal" with a generic detail.
ApiError problem_for(const Error& error);

}  // namespace flashmat::server
