// SHA-256 and hex, shared by the server and the client: both compute a capture's content hash
// (content_sha256 in api.h), and the client's batch manifest must match what the server
// deduplicates. OpenSSL's libcrypto underneath; it stays out of this header.
//
// Thread safety: a Sha256 object is used by one thread at a time; the functions are pure.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace flashmat::proto {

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

// Two lowercase hex digits per byte.
std::string to_hex(const uint8_t* data, size_t size);

}  // namespace flashmat::proto
