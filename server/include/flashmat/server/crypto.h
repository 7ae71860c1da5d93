// Hashes and random tokens for the service (OpenSSL underneath): content hashes for
// deduplication and ETags, API key tokens and capture ids. Thread-safe.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace flashmat::server {

// Incremental SHA-256.
class Sha256 {
 public:
  Sha256();
  ~Sha256();
  Sha256(const Sha256&) = delete;
  Sha256& operator=(const Sha256&) = delete;

  Sha256& update(const void* data, size_t size);
  Sha256& update(std::string_view text) { return update(text.data(), text.size()); }
  Sha256& update(const std::vector<uint8_t>& bytes) { return update(bytes.data(), bytes.size()); }
  std::string hex();  // finishes; lowercase, 64 characters

 private:
  void* ctx_;  // EVP_MD_CTX
};

std::string sha256_hex(std::string_view text);
std::string sha256_hex(const std::vector<uint8_t>& bytes);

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
