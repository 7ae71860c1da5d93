// HEIF / HEIC (the iPhone's default format) through libheif: the container's primary image,
// its size and EXIF block without decoding pixels, then its pixels. libheif applies the
// file's own rotation and mirroring (irot / imir) while decoding, and those supersede the EXIF
// orientation (HEIF specifies so), so the size reported here is already the displayed one and
// the orientation is left at 1 by the caller.
#include <libheif/heif.h>

#include <algorithm>
#include <cstring>
#include <memory>
#include <opencv2/imgproc.hpp>
#include <string>

#include "flashmat/base/error.h"
#include "photo_internal.h"

namespace flashmat::photo_detail {
namespace {

const uint8_t kExifHeader[] = {'E', 'x', 'i', 'f', 0, 0};

// libheif (1.15) can bound only each side of what it decodes, not the area, so a derived image
// (a grid or overlay) may decode to side x side pixels whatever its declared size. Refusing
// images more elongated than this keeps that at most this many times the declared area.
constexpr int kMaxAspectRatio = 4;

[[noreturn]] void corrupt(const std::string& why) {
  throw Error(ErrorCode::kCorruptImage, "HEIF image is corrupt: " + why);
}

void check(const heif_error& e, const char* what) {
  if (e.code != heif_error_Ok) corrupt(std::string(what) + ": " + (e.message ? e.message : "?"));
}

struct Context {
  std::unique_ptr<heif_context, void (*)(heif_context*)> ctx{heif_context_alloc(), heif_context_free};
  std::unique_ptr<heif_image_handle, void (*)(const heif_image_handle*)> handle{
      nullptr, heif_image_handle_release};
};

// Reads the container (no pixels) and the primary image's handle. `bytes` must outlive it.
Context open(const std::vector<uint8_t>& bytes) {
  Context c;
  if (!c.ctx) corrupt("out of memory");
  check(heif_context_read_from_memory_without_copy(c.ctx.get(), bytes.data(), bytes.size(),
                                                   nullptr),
        "cannot read the container");
  heif_image_handle* handle = nullptr;
  check(heif_context_get_primary_image_handle(c.ctx.get(), &handle), "no primary image");
  c.handle.reset(handle);
  return c;
}

}  // namespace

bool looks_like_heif(const std::vector<uint8_t>& bytes) {
  if (bytes.size() < 12 || std::memcmp(bytes.data() + 4, "ftyp", 4) != 0) return false;
  const heif_filetype_result r = heif_check_filetype(bytes.data(), int(std::min<size_t>(bytes.size(), 1 << 16)));
  return r == heif_filetype_yes_supported || r == heif_filetype_maybe;
}

Container parse_heif(const std::vector<uint8_t>& bytes) {
  Context c = open(bytes);
  Container out;
  out.format = "heif";
  out.width = heif_image_handle_get_width(c.handle.get());
  out.height = heif_image_handle_get_height(c.handle.get());
  if (out.width <= 0 || out.height <= 0) corrupt("no image size");
  if (std::max(out.width, out.height) >
      int64_t(kMaxAspectRatio) * std::min(out.width, out.height)) {
    throw Error(ErrorCode::kUnsupported,
                "HEIF image of " + std::to_string(out.width) + "x" + std::to_string(out.height) +
                    " pixels is more elongated than " + std::to_string(kMaxAspectRatio) +
                    ":1; flashmat refuses those (a flat material's flash photo is near square)");
  }
  heif_item_id id = 0;
  if (heif_image_handle_get_list_of_metadata_block_IDs(c.handle.get(), "Exif", &id, 1) == 1) {
    const size_t n = heif_image_handle_get_metadata_size(c.handle.get(), id);
    std::vector<uint8_t> block(n);
    if (n > 4 && heif_image_handle_get_metadata(c.handle.get(), id, block.data()).code ==
                     heif_error_Ok) {
      // The block starts with a 4-byte big-endian offset to the TIFF header; libexif wants
      // the JPEG-style "Exif\0\0" prefix in front of the TIFF structure instead.
      const size_t skip = 4 + ((size_t(block[0]) << 24) | (size_t(block[1]) << 16) |
                               (size_t(block[2]) << 8) | size_t(block[3]));
      if (skip < n) {
        out.exif.assign(kExifHeader, kExifHeader + sizeof kExifHeader);
        out.exif.insert(out.exif.end(), block.begin() + int64_t(skip), block.end());
      }
    }
  }
  return out;
}

cv::Mat decode_heif_pixels(const std::vector<uint8_t>& bytes) {
  Context c = open(bytes);
  // The caller bounded the size the container declares (ispe), but a grid image's pixels are
  // allocated from its own grid descriptor, which may claim far more: a few hundred bytes
  // could make libheif allocate gigabytes. No side decoded may exceed the declared longer
  // side, and parse_heif bounded the aspect ratio, so nothing decodes to more than
  // kMaxAspectRatio times the declared area.
  const int side = std::max(heif_image_handle_get_width(c.handle.get()),
                            heif_image_handle_get_height(c.handle.get()));
  heif_context_set_maximum_image_size_limit(c.ctx.get(), side + 1);
  const bool deep = heif_image_handle_get_luma_bits_per_pixel(c.handle.get()) > 8;
  heif_image* raw = nullptr;
  check(heif_decode_image(c.handle.get(), &raw, heif_colorspace_RGB,
                          deep ? heif_chroma_interleaved_RRGGBB_LE : heif_chroma_interleaved_RGB,
                          nullptr),
        "cannot decode the image");
  std::unique_ptr<heif_image, void (*)(const heif_image*)> image(raw, heif_image_release);
  const int w = heif_image_get_width(raw, heif_channel_interleaved);
  const int h = heif_image_get_height(raw, heif_channel_interleaved);
  int stride = 0;
  const uint8_t* data = heif_image_get_plane_readonly(raw, heif_channel_interleaved, &stride);
  if (!data || w <= 0 || h <= 0) corrupt("the decoder returned no pixels");
  cv::Mat rgb(h, w, deep ? CV_16UC3 : CV_8UC3, const_cast<uint8_t*>(data), size_t(stride));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);  // copies out of libheif's buffer
  if (deep) {
    // 10- or 12-bit samples in the low bits: scale to the full 16-bit range.
    const int bits = heif_image_get_bits_per_pixel_range(raw, heif_channel_interleaved);
    if (bits > 8 && bits < 16) bgr.convertTo(bgr, CV_16UC3, 65535.0 / ((1 << bits) - 1));
  }
  return bgr;
}

}  // namespace flashmat::photo_detail
