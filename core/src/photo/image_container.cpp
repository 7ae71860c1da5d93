// Walks JPEG markers and PNG chunks to find the format, the declared size and the EXIF block,
// and to refuse truncated files: OpenCV's decoders return a partly grey image for a cut JPEG,
// and a declared size must be checked before any decoder allocates for it.
#include <cstring>

#include "flashmat/base/error.h"
#include "flashmat/photo/photo.h"
#include "photo_internal.h"

namespace flashmat::photo_detail {

namespace {

constexpr uint8_t kPngMagic[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
constexpr char kExifHeader[6] = {'E', 'x', 'i', 'f', 0, 0};

uint32_t be16(const uint8_t* p) { return (uint32_t(p[0]) << 8) | p[1]; }
uint32_t be32(const uint8_t* p) {
  return (uint32_t(p[0]) << 24) | (uint32_t(p[1]) << 16) | (uint32_t(p[2]) << 8) | p[3];
}

[[noreturn]] void corrupt(const std::string& format, const std::string& why) {
  throw Error(ErrorCode::kCorruptImage, format + " image is corrupt: " + why);
}

bool is_sof(uint8_t m) {
  // SOF0..SOF15 except DHT (C4), JPG (C8) and DAC (CC).
  return m >= 0xC0 && m <= 0xCF && m != 0xC4 && m != 0xC8 && m != 0xCC;
}

// Skips entropy-coded data after a scan header; returns the offset of the next marker's 0xFF.
size_t skip_entropy_data(const uint8_t* d, size_t n, size_t pos) {
  while (true) {
    const void* hit = pos < n ? std::memchr(d + pos, 0xFF, n - pos) : nullptr;
    if (!hit) corrupt("JPEG", "truncated inside the compressed data (no end-of-image marker)");
    pos = static_cast<const uint8_t*>(hit) - d;
    if (pos + 1 >= n) corrupt("JPEG", "truncated inside the compressed data");
    const uint8_t next = d[pos + 1];
    if (next == 0x00 || (next >= 0xD0 && next <= 0xD7)) {
      pos += 2;  // stuffed 0xFF byte or restart marker: still inside the scan
    } else if (next == 0xFF) {
      pos += 1;  // fill byte before a marker
    } else {
      return pos;
    }
  }
}

Container parse_jpeg(const std::vector<uint8_t>& bytes) {
  const uint8_t* d = bytes.data();
  const size_t n = bytes.size();
  Container c;
  c.format = "jpeg";
  bool have_sof = false;
  size_t pos = 2;  // after SOI
  while (true) {
    // Tolerate stray bytes between segments (libjpeg does, with a warning).
    while (pos < n && d[pos] != 0xFF) ++pos;
    while (pos < n && d[pos] == 0xFF) ++pos;  // marker prefix and fill bytes
    if (pos >= n) corrupt("JPEG", "truncated (no end-of-image marker)");
    const uint8_t marker = d[pos++];
    if (marker == 0xD9) break;                                           // EOI
    if (marker == 0x01 || (marker >= 0xD0 && marker <= 0xD7)) continue;  // no payload
    if (marker == 0xD8 || marker == 0x00) corrupt("JPEG", "unexpected marker");
    if (pos + 2 > n) corrupt("JPEG", "truncated segment header");
    const size_t length = be16(d + pos);
    if (length < 2 || pos + length > n) corrupt("JPEG", "truncated or malformed segment");
    const uint8_t* payload = d + pos + 2;
    const size_t payload_size = length - 2;
    if (is_sof(marker) && !have_sof) {
      if (payload_size < 6) corrupt("JPEG", "short frame header");
      c.height = static_cast<int>(be16(payload + 1));
      c.width = static_cast<int>(be16(payload + 3));
      if (c.width == 0 || c.height == 0) corrupt("JPEG", "frame header declares a zero size");
      have_sof = true;
    } else if (marker == 0xE1 && c.exif.empty() && payload_size > sizeof(kExifHeader) &&
               std::memcmp(payload, kExifHeader, sizeof(kExifHeader)) == 0) {
      c.exif.assign(payload, payload + payload_size);
    }
    pos += length;
    if (marker == 0xDA) {
      if (!have_sof) corrupt("JPEG", "scan before frame header");
      pos = skip_entropy_data(d, n, pos);
    }
  }
  if (!have_sof) corrupt("JPEG", "no frame header");
  return c;
}

Container parse_png(const std::vector<uint8_t>& bytes) {
  const uint8_t* d = bytes.data();
  const size_t n = bytes.size();
  Container c;
  c.format = "png";
  size_t pos = sizeof(kPngMagic);
  bool first = true, have_data = false;
  while (true) {
    if (pos + 8 > n) corrupt("PNG", "truncated (no IEND chunk)");
    const size_t length = be32(d + pos);
    const uint8_t* type = d + pos + 4;
    if (length > 0x7FFFFFFFu || length > n - pos - 8 || n - pos - 8 - length < 4) {
      corrupt("PNG", "truncated or malformed chunk");
    }
    const uint8_t* payload = d + pos + 8;
    if (first) {
      if (std::memcmp(type, "IHDR", 4) != 0 || length != 13) corrupt("PNG", "missing IHDR");
      const uint32_t w = be32(payload), h = be32(payload + 4);
      if (w == 0 || h == 0 || w > 0x7FFFFFFFu || h > 0x7FFFFFFFu) {
        corrupt("PNG", "header declares an invalid size");
      }
      c.width = static_cast<int>(w);
      c.height = static_cast<int>(h);
      first = false;
    } else if (std::memcmp(type, "IDAT", 4) == 0) {
      have_data = true;
    } else if (std::memcmp(type, "eXIf", 4) == 0 && c.exif.empty() && length > 0) {
      // PNG stores the bare TIFF structure; libexif wants the JPEG-style prefix.
      c.exif.assign(kExifHeader, kExifHeader + sizeof(kExifHeader));
      c.exif.insert(c.exif.end(), payload, payload + length);
    } else if (std::memcmp(type, "IEND", 4) == 0) {
      break;
    }
    pos += 12 + length;  // length, type, data, CRC
  }
  if (!have_data) corrupt("PNG", "no image data");
  return c;
}

}  // namespace

Container parse_container(const std::vector<uint8_t>& bytes) {
  if (bytes.empty()) throw Error(ErrorCode::kEmptyInput, "image is empty (0 bytes)");
  const uint8_t* d = bytes.data();
  const size_t n = bytes.size();
  if (n >= 3 && d[0] == 0xFF && d[1] == 0xD8 && d[2] == 0xFF) return parse_jpeg(bytes);
  if (n >= sizeof(kPngMagic) && std::memcmp(d, kPngMagic, sizeof(kPngMagic)) == 0) {
    return parse_png(bytes);
  }
  if (looks_like_heif(bytes)) return parse_heif(bytes);
  if (n >= 12 && std::memcmp(d + 4, "ftyp", 4) == 0) {
    throw Error(ErrorCode::kNotAnImage,
                "an ISO-media file that is not a HEIF/HEIC image; send JPEG, PNG or HEIC");
  }
  throw Error(ErrorCode::kNotAnImage, "not a JPEG, PNG or HEIC image (unrecognised signature)");
}

}  // namespace flashmat::photo_detail

namespace flashmat {

ImageHeader read_image_header(const std::vector<uint8_t>& bytes) {
  const photo_detail::Container c = photo_detail::parse_container(bytes);
  return {c.format, c.width, c.height};
}

}  // namespace flashmat
