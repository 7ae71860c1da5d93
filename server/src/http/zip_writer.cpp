#include "http/zip_writer.h"

#include <zlib.h>

#include <limits>
#include <stdexcept>

namespace flashmat::server {
namespace {

// 1 Jan 2020 00:00 in MS-DOS format: a fixed stamp keeps archives reproducible.
constexpr uint16_t kDosTime = 0;
constexpr uint16_t kDosDate = ((2020 - 1980) << 9) | (1 << 5) | 1;
constexpr uint16_t kVersion = 20;  // 2.0: the oldest that readers all accept
constexpr uint16_t kUtf8Flag = 1 << 11;

void u16(std::vector<uint8_t>& o, uint32_t v) {
  o.push_back(v & 0xff);
  o.push_back((v >> 8) & 0xff);
}

void u32(std::vector<uint8_t>& o, uint32_t v) {
  for (int i = 0; i < 4; ++i) o.push_back((v >> (8 * i)) & 0xff);
}

uint32_t checked(size_t v) {
  if (v > std::numeric_limits<uint32_t>::max()) throw std::length_error("zip too large");
  return static_cast<uint32_t>(v);
}

}  // namespace

void ZipWriter::add(const std::string& name, const std::vector<uint8_t>& data) {
  if (entries_.size() >= 0xffff || name.size() > 0xffff) throw std::length_error("zip entries");
  Entry e;
  e.name = name;
  e.size = checked(data.size());
  e.crc = static_cast<uint32_t>(crc32(crc32(0L, Z_NULL, 0), data.data(), e.size));
  e.offset = checked(out_.size());
  u32(out_, 0x04034b50);  // local file header
  u16(out_, kVersion);
  u16(out_, kUtf8Flag);
  u16(out_, 0);  // stored
  u16(out_, kDosTime);
  u16(out_, kDosDate);
  u32(out_, e.crc);
  u32(out_, e.size);  // compressed size
  u32(out_, e.size);  // uncompressed size
  u16(out_, static_cast<uint32_t>(name.size()));
  u16(out_, 0);  // extra field length
  out_.insert(out_.end(), name.begin(), name.end());
  out_.insert(out_.end(), data.begin(), data.end());
  checked(out_.size());
  entries_.push_back(e);
}

void ZipWriter::add(const std::string& name, const std::string& text) {
  add(name, std::vector<uint8_t>(text.begin(), text.end()));
}

std::vector<uint8_t> ZipWriter::finish() {
  uint32_t directory_offset = checked(out_.size());
  for (const auto& e : entries_) {
    u32(out_, 0x02014b50);  // central directory header
    u16(out_, kVersion);    // made by
    u16(out_, kVersion);    // needed
    u16(out_, kUtf8Flag);
    u16(out_, 0);
    u16(out_, kDosTime);
    u16(out_, kDosDate);
    u32(out_, e.crc);
    u32(out_, e.size);
    u32(out_, e.size);
    u16(out_, static_cast<uint32_t>(e.name.size()));
    u16(out_, 0);  // extra
    u16(out_, 0);  // comment
    u16(out_, 0);  // disk number
    u16(out_, 0);  // internal attributes
    u32(out_, 0);  // external attributes
    u32(out_, e.offset);
    out_.insert(out_.end(), e.name.begin(), e.name.end());
  }
  uint32_t directory_size = checked(out_.size() - directory_offset);
  u32(out_, 0x06054b50);  // end of central directory
  u16(out_, 0);
  u16(out_, 0);
  u16(out_, static_cast<uint32_t>(entries_.size()));
  u16(out_, static_cast<uint32_t>(entries_.size()));
  u32(out_, directory_size);
  u32(out_, directory_offset);
  u16(out_, 0);  // comment length
  std::vector<uint8_t> result;
  result.swap(out_);
  entries_.clear();
  return result;
}

}  // namespace flashmat::server
