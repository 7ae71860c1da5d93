#include "flashmat/server/crypto.h"

#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <openssl/rand.h>

#include <stdexcept>

namespace flashmat::server {

Sha256::Sha256() : ctx_(EVP_MD_CTX_new()) {
  if (!ctx_ || EVP_DigestInit_ex(static_cast<EVP_MD_CTX*>(ctx_), EVP_sha256(), nullptr) != 1)
    throw std::runtime_error("SHA-256 unavailable");
}

Sha256::~Sha256() { EVP_MD_CTX_free(static_cast<EVP_MD_CTX*>(ctx_)); }

Sha256& Sha256::update(const void* data, size_t size) {
  EVP_DigestUpdate(static_cast<EVP_MD_CTX*>(ctx_), data, size);
  return *this;
}

std::string Sha256::hex() {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int n = 0;
  EVP_DigestFinal_ex(static_cast<EVP_MD_CTX*>(ctx_), digest, &n);
  static const char* kHex = "0123456789abcdef";
  std::string out;
  for (unsigned int i = 0; i < n; ++i) {
    out += kHex[digest[i] >> 4];
    out += kHex[digest[i] & 15];
  }
  return out;
}

std::string sha256_hex(std::string_view text) { return Sha256().update(text).hex(); }
std::string sha256_hex(const std::vector<uint8_t>& bytes) { return Sha256().update(bytes).hex(); }

std::vector<uint8_t> random_bytes(size_t count) {
  std::vector<uint8_t> out(count);
  if (RAND_bytes(out.data(), static_cast<int>(count)) != 1)
    throw std::runtime_error("no random bytes available");
  return out;
}

std::string new_capture_id() {
  static const char* kBase32 = "abcdefghijklmnopqrstuvwxyz234567";
  auto bytes = random_bytes(17);
  std::string id = "cap_";
  // 26 characters x 5 bits = 130 bits from the 136 random ones.
  uint32_t acc = 0;
  int bits = 0;
  size_t next = 0;
  while (id.size() < 30) {
    if (bits < 5) {
      acc = (acc << 8) | bytes[next++];
      bits += 8;
    }
    id += kBase32[(acc >> (bits - 5)) & 31];
    bits -= 5;
  }
  return id;
}

std::string new_api_token() {
  static const char* kB64 = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_";
  auto bytes = random_bytes(32);
  std::string token = "fmk_";
  uint32_t acc = 0;
  int bits = 0;
  for (uint8_t b : bytes) {
    acc = (acc << 8) | b;
    bits += 8;
    while (bits >= 6) {
      token += kB64[(acc >> (bits - 6)) & 63];
      bits -= 6;
    }
  }
  if (bits > 0) token += kB64[(acc << (6 - bits)) & 63];
  return token;
}

std::string new_request_id() {
  static const char* kHex = "0123456789abcdef";
  std::string out;
  for (uint8_t b : random_bytes(8)) {
    out += kHex[b >> 4];
    out += kHex[b & 15];
  }
  return out;
}

bool equal_constant_time(std::string_view a, std::string_view b) {
  return a.size() == b.size() && CRYPTO_memcmp(a.data(), b.data(), a.size()) == 0;
}

}  // namespace flashmat::server
