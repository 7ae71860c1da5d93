// A minimal ZIP writer: stored entries (no compression: PNGs are compressed already), CRC-32
// from zlib, no ZIP64 (every entry and the archive stay under 4 GiB), fixed timestamps so the
// same files give the same bytes (and the same ETag).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace flashmat::server {

class ZipWriter {
 public:
  // Names are stored as given (use forward slashes, no leading slash). Throws
  // std::length_error past the format's 4 GiB / 65535-entry limits.
  void add(const std::string& name, const std::vector<uint8_t>& data);
  void add(const std::string& name, const std::string& text);
  std::vector<uint8_t> finish();  // the archive; the writer is empty afterwards

 private:
  struct Entry {
    std::string name;
    uint32_t crc = 0, size = 0, offset = 0;
  };
  std::vector<uint8_t> out_;
  std::vector<Entry> entries_;
};

}  // namespace flashmat::server
