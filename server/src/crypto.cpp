#include "crypto.h"

#include <openssl/crypto.h>
#include <openssl/rand.h>

#include <stdexcept>

namespace flashmat::server {
namespace {

// RFC 4648 alphabets; base32 in lowercase, as valid_capture_id expects.
constexpr const char* kBase32 = "abcdefghijklmnopqrstuvwxyz234567";
constexpr const char* kBase64Url =
    "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_";

// `bytes` as characters of `alphabet`, `bits` (5: base32, 6: base64url) per character, most
// significant bits first; a last partial group is padded with zero bits. No '=' padding.
std::string encode_bits(const std::vector<uint8_t>& bytes, const char* alphabet, int bits) {
  const uint32_t mask = (1u << bits) - 1;
  std::string out;
  uint32_t acc = 0;  // only the low `have` bits are pending
  int have = 0;
  for (uint8_t b : bytes) {
    acc = (acc << 8) | b;
    have += 8;
    while (have >= bits) {
      out += alphabet[(acc >> (have - bits)) & mask];
      have -= bits;
    }
  }
  if (have > 0) out += alphabet[(acc << (bits - have)) & mask];
  return out;
}

}  // namespace

std::vector<uint8_t> random_bytes(size_t count) {
  std::vector<uint8_t> out(count);
  if (RAND_bytes(out.data(), static_cast<int>(count)) != 1)
    throw std::runtime_error("no random bytes available");
  return out;
}

std::string new_capture_id() {
  // 26 characters x 5 bits = 130 bits from the 136 random ones.
  return "cap_" + encode_bits(random_bytes(17), kBase32, 5).substr(0, 26);
}

std::string new_api_token() { return "fmk_" + encode_bits(random_bytes(32), kBase64Url, 6); }

std::string new_request_id() {
  auto bytes = random_bytes(8);
  return proto::to_hex(bytes.data(), bytes.size());
}

bool equal_constant_time(std::string_view a, std::string_view b) {
  return a.size() == b.size() && CRYPTO_memcmp(a.data(), b.data(), a.size()) == 0;
}

}  // namespace flashmat::server
