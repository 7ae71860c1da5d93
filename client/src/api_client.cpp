#include "flashmat/client/api_client.h"

#include <httplib.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <thread>

namespace flashmat::client {
namespace {

using nlohmann::json;

std::string percent_encode(const std::string& s) {
  static const char* kHex = "0123456789ABCDEF";
  std::string out;
  for (unsigned char c : s) {
    if (std::isalnum(c) || c == '-' || c == '_' || c == '.' || c == '~') {
      out += static_cast<char>(c);
    } else {
      out += '%';
      out += kHex[c >> 4];
      out += kHex[c & 15];
    }
  }
  return out;
}

std::string with_query(const std::string& path,
                       const std::vector<std::pair<std::string, std::string>>& fields) {
  std::string out = path;
  char sep = '?';
  for (const auto& [k, v] : fields) {
    out += sep + percent_encode(k) + "=" + percent_encode(v);
    sep = '&';
  }
  return out;
}

int parse_retry_after(const httplib::Response& res) {
  std::string v = res.get_header_value("Retry-After");
  if (v.empty() || v.size() > 6 || v.find_first_not_of("0123456789") != std::string::npos)
    return -1;
  return std::stoi(v);
}

// Turns a failed exchange into a ClientError; returns the response when it is 2xx/304.
// What went wrong before any answer, said with what was tried and what to do about it.
std::string transport_failure(const httplib::Result& result, const ClientConfig& config) {
  const std::string& url = config.url;
  switch (result.error()) {
    case httplib::Error::Connection:
      return "cannot connect to " + url +
             " (connection refused or unreachable): is flashmat-server running there? Give "
             "its address with --url or FLASHMAT_URL";
    case httplib::Error::ConnectionTimeout:
      return "no connection to " + url + " within " + std::to_string(config.connect_timeout_s) +
             " s: check the address (--url) and the network";
    case httplib::Error::Read:
      return "the connection to " + url + " broke or timed out while reading (--timeout " +
             std::to_string(config.timeout_s) + " s); retry, or raise --timeout";
    case httplib::Error::Write:
      return "the connection to " + url + " broke while sending (--timeout " +
             std::to_string(config.timeout_s) + " s); retry, or raise --timeout";
    case httplib::Error::SSLConnection:
    case httplib::Error::SSLServerVerification:
      return "TLS with " + url + " failed (" + httplib::to_string(result.error()) +
             "): check the certificate and that the URL's scheme is right";
    default:
      return "request to " + url + " failed: " + httplib::to_string(result.error());
  }
}

const httplib::Response& check(const httplib::Result& result, const std::string& what,
                               const ClientConfig& config) {
  if (!result) throw ClientError(0, std::nullopt, what + ": " + transport_failure(result, config));
  const httplib::Response& res = *result;
  if ((res.status >= 200 && res.status < 300) || res.status == 304) return res;
  std::optional<proto::Problem> problem;
  std::string message = what + ": HTTP " + std::to_string(res.status);
  try {
    auto j = json::parse(res.body);
    problem = j.get<proto::Problem>();
    if (!problem->detail.empty()) message = what + ": " + problem->detail;
  } catch (const std::exception&) {
    // Not a problem document (a proxy's error page, say): keep the status line.
  }
  throw ClientError(res.status, problem, message, parse_retry_after(res));
}

template <typename T>
T parse_body(const httplib::Response& res, const std::string& what) {
  try {
    return json::parse(res.body).get<T>();
  } catch (const std::exception& e) {
    throw ClientError(res.status, std::nullopt, what + ": unreadable response (" + e.what() + ")");
  }
}

}  // namespace

ClientConfig config_from_env() {
  ClientConfig c;
  if (const char* url = std::getenv("FLASHMAT_URL")) c.url = url;
  if (const char* key = std::getenv("FLASHMAT_API_KEY")) c.api_key = key;
  return c;
}

bool ClientError::retryable() const {
  return status_ == 0 || status_ == 429 || status_ == 502 || status_ == 503 || status_ == 504;
}

ApiClient::ApiClient(ClientConfig config) : config_(std::move(config)) {
  http_ = std::make_unique<httplib::Client>(config_.url);
  if (!http_->is_valid()) throw ClientError(0, std::nullopt, "invalid server URL " + config_.url);
  http_->set_connection_timeout(config_.connect_timeout_s, 0);
  http_->set_read_timeout(config_.timeout_s, 0);
  http_->set_write_timeout(config_.timeout_s, 0);
  http_->set_keep_alive(true);
  http_->set_tcp_nodelay(true);  // small requests must not wait for delayed ACKs
  if (!config_.api_key.empty()) http_->set_bearer_token_auth(config_.api_key);
}

ApiClient::~ApiClient() = default;

UploadResult ApiClient::upload(const std::vector<uint8_t>& photo, const std::string& content_type,
                               const proto::CaptureParams& params,
                               const std::string& idempotency_key) {
  httplib::Headers headers;
  if (!idempotency_key.empty()) headers.emplace("Idempotency-Key", idempotency_key);
  auto path = with_query(proto::captures_path(), proto::capture_param_fields(params));
  auto result = http_->Post(path.c_str(), headers, reinterpret_cast<const char*>(photo.data()),
                            photo.size(), content_type.c_str());
  const auto& res = check(result, "upload", config_);
  return {parse_body<proto::CaptureResource>(res, "upload"), res.status};
}

proto::CaptureResource ApiClient::get(const std::string& id) {
  auto result = http_->Get(proto::capture_path(id).c_str());
  return parse_body<proto::CaptureResource>(check(result, "status " + id, config_), "status");
}

proto::CaptureList ApiClient::list(int limit, const std::string& cursor) {
  std::vector<std::pair<std::string, std::string>> q = {{"limit", std::to_string(limit)}};
  if (!cursor.empty()) q.emplace_back("cursor", cursor);
  auto result = http_->Get(with_query(proto::captures_path(), q).c_str());
  return parse_body<proto::CaptureList>(check(result, "list", config_), "list");
}

void ApiClient::remove(const std::string& id) {
  auto result = http_->Delete(proto::capture_path(id).c_str());
  check(result, "delete " + id, config_);
}

proto::Readiness ApiClient::ready() {
  auto result = http_->Get(proto::readiness_path());
  return parse_body<proto::Readiness>(check(result, "readyz", config_), "readyz");
}

std::vector<uint8_t> ApiClient::fetch(const std::string& path) {
  auto result = http_->Get(path.c_str());
  const auto& res = check(result, "download " + path, config_);
  return std::vector<uint8_t>(res.body.begin(), res.body.end());
}

proto::CaptureResource ApiClient::wait(
    const std::string& id, std::chrono::seconds timeout,
    const std::function<void(const proto::CaptureResource&)>& on_poll) {
  auto deadline = std::chrono::steady_clock::now() + timeout;
  auto interval = std::chrono::milliseconds(100);
  for (;;) {
    proto::CaptureResource c;
    with_retries([&] { c = get(id); });
    if (on_poll) on_poll(c);
    if (c.state == proto::CaptureState::kDone || c.state == proto::CaptureState::kFailed) return c;
    if (std::chrono::steady_clock::now() + interval > deadline)
      throw ClientError(0, std::nullopt,
                        "capture " + id + " still " + proto::state_name(c.state) + " after " +
                            std::to_string(timeout.count()) + " s");
    std::this_thread::sleep_for(interval);
    interval = std::min(interval * 2, std::chrono::milliseconds(1000));
  }
}

void with_retries(
    const std::function<void()>& fn, const RetryPolicy& policy,
    const std::function<void(const ClientError&, std::chrono::milliseconds)>& on_retry) {
  thread_local std::mt19937 rng(std::random_device{}());
  for (int attempt = 1;; ++attempt) {
    try {
      fn();
      return;
    } catch (const ClientError& e) {
      if (!e.retryable() || attempt >= policy.max_attempts) throw;
      std::chrono::milliseconds wait;
      if (e.retry_after_s() >= 0) {
        wait = std::chrono::seconds(e.retry_after_s());
      } else {
        auto cap = std::min(policy.max_delay, policy.base_delay * (1 << std::min(attempt, 16)));
        wait =
            std::chrono::milliseconds(std::uniform_int_distribution<int64_t>(0, cap.count())(rng));
      }
      wait = std::min(wait, policy.max_delay);
      if (on_retry) on_retry(e, wait);
      std::this_thread::sleep_for(wait);
    }
  }
}

std::string sniff_content_type(const std::vector<uint8_t>& b) {
  if (b.size() >= 3 && b[0] == 0xFF && b[1] == 0xD8 && b[2] == 0xFF) return "image/jpeg";
  if (b.size() >= 8 && b[0] == 0x89 && b[1] == 'P' && b[2] == 'N' && b[3] == 'G')
    return "image/png";
  if (b.size() >= 12 && b[4] == 'f' && b[5] == 't' && b[6] == 'y' && b[7] == 'p') return "image/heic";
  return "application/octet-stream";
}

std::string describe(const ClientError& e) {
  std::string out = e.what();
  if (e.status() > 0) {
    out += " (";
    if (!e.slug().empty()) out += e.slug() + ", ";
    out += "HTTP " + std::to_string(e.status());
    if (e.problem() && !e.problem()->request_id.empty())
      out += ", request " + e.problem()->request_id;
    out += ")";
  }
  return out;
}

std::vector<uint8_t> read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + path);
  return std::vector<uint8_t>(std::istreambuf_iterator<char>(in), {});
}

}  // namespace flashmat::client
