// Private to the stores: what the SQLite and PostgreSQL stores (store.h) define alike, so that
// both keep the same rows, the same retention and the same words.
#pragma once

#include <cstdint>
#include <string>

namespace flashmat::server {

// The captures columns every store query reads, in the order read_capture expects.
constexpr const char* kCaptureColumns =
    "seq, id, tenant, state, params, photo_info, content_sha256, timings, error_slug, "
    "error_detail, model, model_trained, attempts, created_ms, updated_ms, started_ms, "
    "finished_ms, refinement";

// Idempotency keys are kept a day: long enough for any client retry loop.
constexpr int64_t kIdempotencyTtlMs = 24LL * 3600 * 1000;

// The error detail of a capture that started max_attempts times without finishing.
inline std::string crash_detail(int max_attempts) {
  return "processing this capture stopped its worker " + std::to_string(max_attempts) +
         " times; it will not be retried";
}

}  // namespace flashmat::server
