// A client of the capture API (proto/openapi.yaml) over cpp-httplib, speaking only the proto
// types. Failures are ClientError: an HTTP problem (status, problem details, Retry-After) or a
// network failure (no status). `with_retries` retries what is safe to retry.
//
// Thread safety: an ApiClient holds one connection and is used by one thread at a time; make
// one per thread.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "flashmat/proto/api.h"

namespace httplib {
class Client;
}

namespace flashmat::client {

struct ClientConfig {
  std::string url = "http://127.0.0.1:8080";  // scheme://host[:port], no path
  std::string api_key;                        // sent as Authorization: Bearer
  int connect_timeout_s = 5;
  int timeout_s = 60;  // per read/write
};

// Reads FLASHMAT_URL and FLASHMAT_API_KEY into the defaults.
ClientConfig config_from_env();

class ClientError : public std::runtime_error {
 public:
  ClientError(int status, std::optional<proto::Problem> problem, std::string message,
              int retry_after_s = -1)
      : std::runtime_error(std::move(message)),
        status_(status),
        problem_(std::move(problem)),
        retry_after_s_(retry_after_s) {}

  int status() const { return status_; }  // 0: network failure, no response
  const std::optional<proto::Problem>& problem() const { return problem_; }
  std::string slug() const { return problem_ ? proto::problem_slug(problem_->type) : ""; }
  int retry_after_s() const { return retry_after_s_; }  // -1 when absent
  // Network failures, 502-504 and 429 may succeed later.
  bool retryable() const;

 private:
  int status_;
  std::optional<proto::Problem> problem_;
  int retry_after_s_;
};

struct UploadResult {
  proto::CaptureResource capture;
  int status = 0;  // 202 new, 200 duplicate of an existing capture
};

class ApiClient {
 public:
  explicit ApiClient(ClientConfig config);
  ~ApiClient();
  ApiClient(const ApiClient&) = delete;
  ApiClient& operator=(const ApiClient&) = delete;

  // content_type: image/jpeg or image/png (see sniff_content_type). An empty key sends none.
  UploadResult upload(const std::vector<uint8_t>& photo, const std::string& content_type,
                      const proto::CaptureParams& params, const std::string& idempotency_key);
  proto::CaptureResource get(const std::string& id);
  proto::CaptureList list(int limit, const std::string& cursor);
  void remove(const std::string& id);
  proto::Readiness ready();
  // Any GET below the server (a path from proto's *_path functions): the body bytes.
  std::vector<uint8_t> fetch(const std::string& path);

  // Polls until the capture is done or failed; network blips and 503s are retried. Throws
  // ClientError (status 0) on timeout.
  proto::CaptureResource wait(
      const std::string& id, std::chrono::seconds timeout,
      const std::function<void(const proto::CaptureResource&)>& on_poll = nullptr);

  const ClientConfig& config() const { return config_; }

 private:
  ClientConfig config_;
  std::unique_ptr<httplib::Client> http_;
};

struct RetryPolicy {
  int max_attempts = 6;
  std::chrono::milliseconds base_delay{250};
  std::chrono::milliseconds max_delay{10000};
};

// Runs `fn`, retrying retryable ClientErrors with exponential backoff and full jitter, or the
// server's Retry-After when it gives one. `on_retry` sees each error before the wait.
void with_retries(
    const std::function<void()>& fn, const RetryPolicy& policy = {},
    const std::function<void(const ClientError&, std::chrono::milliseconds)>& on_retry = nullptr);

// "image/jpeg" or "image/png" from the first bytes, else "application/octet-stream".
std::string sniff_content_type(const std::vector<uint8_t>& bytes);

// A one-line description for a person: detail, problem slug, status and request id.
std::string describe(const ClientError& error);

std::vector<uint8_t> read_file(const std::string& path);  // throws std::runtime_error

}  // namespace flashmat::client
