// Hashes and random tokens for the service (OpenSSL underneath): content hashes for
// deduplication and ETags, API key tokens and capture ids. Thread-safe.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "flashmat/proto/digest.h"

namespace flashmat::server {

// SHA-256 lives in proto, because the client hashes photos the same way.
using proto::Sha256;
using proto::sha256_hex;

// Cryptographically random bytes; throws std::runtime_error if the system has none.
std::vector<uint8_t> random_bytes(size_t count);

// "cap_" + 26 base32 characters (130 bits, 128 of them random).
std::string new_capture_id();
// "fmk_" + 43 base64url characters (256 random bits): an API key token.
std::string new_api_token();
// A short random request id (16 hex characters).
std::string new_request_id();

// Constant-time comparison, for secrets.
bool equal_constant_time(std::string_view a, std::string_view b);

}  // namespace flashmat::server
