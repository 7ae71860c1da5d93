// Test images made byte by byte, for what cv::imencode cannot produce: grey+alpha PNGs,
// headers that lie about their size, and JPEGs carrying hand-built EXIF blocks.
#pragma once

#include <algorithm>
#include <cstdint>
#include <functional>
#include <opencv2/imgcodecs.hpp>
#include <optional>
#include <string>
#include <vector>

#include "flashmat/base/error.h"

namespace flashmat::test {

// The code of the flashmat::Error `f` throws; nullopt when it returns normally.
inline std::optional<ErrorCode> error_code_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.code();
  }
  return std::nullopt;
}

inline std::vector<uint8_t> encode(const cv::Mat& image, const std::string& ext,
                                   const std::vector<int>& params = {}) {
  std::vector<uint8_t> bytes;
  cv::imencode(ext, image, bytes, params);
  return bytes;
}

inline uint32_t crc32(const uint8_t* data, size_t n, uint32_t crc = 0) {
  crc = ~crc;
  for (size_t i = 0; i < n; ++i) {
    crc ^= data[i];
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
  }
  return ~crc;
}

inline void put_be32(std::vector<uint8_t>& out, uint32_t v) {
  for (int s = 24; s >= 0; s -= 8) out.push_back(static_cast<uint8_t>(v >> s));
}

inline void png_chunk(std::vector<uint8_t>& out, const char* type,
                      const std::vector<uint8_t>& data) {
  put_be32(out, static_cast<uint32_t>(data.size()));
  const size_t start = out.size();
  out.insert(out.end(), type, type + 4);
  out.insert(out.end(), data.begin(), data.end());
  put_be32(out, crc32(out.data() + start, out.size() - start));
}

// zlib stream of stored (uncompressed) deflate blocks: valid input for any inflater.
inline std::vector<uint8_t> zlib_stored(const std::vector<uint8_t>& raw) {
  std::vector<uint8_t> out = {0x78, 0x01};
  size_t pos = 0;
  do {
    const size_t n = std::min<size_t>(65535, raw.size() - pos);
    const bool last = pos + n == raw.size();
    out.push_back(last ? 1 : 0);
    out.push_back(n & 0xFF);
    out.push_back(n >> 8);
    out.push_back(~n & 0xFF);
    out.push_back((~n >> 8) & 0xFF);
    out.insert(out.end(), raw.begin() + pos, raw.begin() + pos + n);
    pos += n;
  } while (pos < raw.size());
  uint32_t a = 1, b = 0;
  for (uint8_t v : raw) {
    a = (a + v) % 65521;
    b = (b + a) % 65521;
  }
  put_be32(out, (b << 16) | a);
  return out;
}

// A PNG with the given IHDR fields and 8-bit samples `rows` (filter bytes added here).
// `declared_*` may differ from the data to build decompression bombs.
inline std::vector<uint8_t> make_png(uint32_t declared_width, uint32_t declared_height,
                                     uint8_t color_type, const std::vector<uint8_t>& samples,
                                     size_t row_bytes) {
  std::vector<uint8_t> out = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  std::vector<uint8_t> ihdr;
  put_be32(ihdr, declared_width);
  put_be32(ihdr, declared_height);
  ihdr.insert(ihdr.end(), {8, color_type, 0, 0, 0});
  png_chunk(out, "IHDR", ihdr);
  std::vector<uint8_t> raw;
  for (size_t r = 0; r * row_bytes < samples.size(); ++r) {
    raw.push_back(0);  // filter: none
    raw.insert(raw.end(), samples.begin() + r * row_bytes, samples.begin() + (r + 1) * row_bytes);
  }
  png_chunk(out, "IDAT", zlib_stored(raw));
  png_chunk(out, "IEND", {});
  return out;
}

// "Exif\0\0" + little-endian TIFF with IFD0 {Orientation} and an EXIF IFD
// {FocalLengthIn35mmFilm}; a tag is left out when its value is 0.
inline std::vector<uint8_t> make_exif_block(uint16_t orientation, uint16_t focal_35mm) {
  // Offsets inside the TIFF structure count from its 'II', after the 6-byte prefix.
  std::vector<uint8_t> t = {'E', 'x', 'i', 'f', 0, 0, 'I', 'I', 42, 0, 8, 0, 0, 0};
  auto u16 = [&](uint32_t v) {
    t.push_back(v & 0xFF);
    t.push_back((v >> 8) & 0xFF);
  };
  auto u32 = [&](uint32_t v) {
    u16(v & 0xFFFF);
    u16(v >> 16);
  };
  auto entry = [&](uint16_t tag, uint16_t type, uint32_t value) {
    u16(tag);
    u16(type);
    u32(1);
    if (type == 3) {  // SHORT, left-justified in the 4-byte value field
      u16(value);
      u16(0);
    } else {
      u32(value);
    }
  };
  const uint16_t ifd0_count = (orientation ? 1 : 0) + (focal_35mm ? 1 : 0);
  const uint32_t exif_ifd_offset = 8 + 2 + 12 * ifd0_count + 4;
  u16(ifd0_count);
  if (orientation) entry(0x0112, 3, orientation);
  if (focal_35mm) entry(0x8769, 4, exif_ifd_offset);
  u32(0);
  if (focal_35mm) {
    u16(1);
    entry(0xA405, 3, focal_35mm);
    u32(0);
  }
  return t;
}

// Inserts an APP1 segment holding `exif_block` right after the JPEG's SOI marker.
inline std::vector<uint8_t> splice_exif(const std::vector<uint8_t>& jpeg,
                                        const std::vector<uint8_t>& exif_block) {
  const size_t length = exif_block.size() + 2;
  std::vector<uint8_t> out;
  out.reserve(jpeg.size() + length + 2);
  for (uint8_t b : {jpeg[0], jpeg[1], uint8_t{0xFF}, uint8_t{0xE1}, uint8_t(length >> 8),
                    uint8_t(length & 0xFF)}) {
    out.push_back(b);
  }
  out.insert(out.end(), exif_block.begin(), exif_block.end());
  out.insert(out.end(), jpeg.begin() + 2, jpeg.end());
  return out;
}

// Inserts an eXIf chunk (the TIFF part of `exif_block`) right after a PNG's IHDR.
inline std::vector<uint8_t> splice_png_exif(const std::vector<uint8_t>& png,
                                            const std::vector<uint8_t>& exif_block) {
  std::vector<uint8_t> chunk;
  png_chunk(chunk, "eXIf", std::vector<uint8_t>(exif_block.begin() + 6, exif_block.end()));
  const size_t after_ihdr = 33;  // signature (8) + IHDR (25)
  std::vector<uint8_t> out(png.size() + chunk.size());
  std::copy(png.begin(), png.begin() + after_ihdr, out.begin());
  std::copy(chunk.begin(), chunk.end(), out.begin() + after_ihdr);
  std::copy(png.begin() + after_ihdr, png.end(), out.begin() + after_ihdr + chunk.size());
  return out;
}

// Offset of the height field in the first SOF0..SOF2 segment (walking segments), or 0.
inline size_t jpeg_sof_size_offset(const std::vector<uint8_t>& jpeg) {
  size_t pos = 2;
  while (pos + 9 < jpeg.size() && jpeg[pos] == 0xFF) {
    const uint8_t marker = jpeg[pos + 1];
    if (marker >= 0xC0 && marker <= 0xC2) return pos + 5;
    pos += 2 + ((size_t(jpeg[pos + 2]) << 8) | jpeg[pos + 3]);
  }
  return 0;
}

}  // namespace flashmat::test
