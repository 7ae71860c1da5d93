// Any bytes as an uploaded photo: the header walk, the decode (under a 4 MP limit, so one
// input stays fast) and the preparation either succeed or throw flashmat::Error; nothing else
// (no crash, no other exception, no memory error) is allowed.
#include <cstdint>
#include <vector>

#include "flashmat/base/error.h"
#include "flashmat/photo/photo.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::vector<uint8_t> bytes(data, data + size);
  try {
    flashmat::ImageHeader header = flashmat::read_image_header(bytes);
    if (int64_t(header.width) * header.height > 4'000'000) return 0;
    flashmat::PhotoInfo info;
    cv::Mat image = flashmat::decode_image(bytes, 4'000'000, &info);
    if (image.cols != info.width || image.rows != info.height) __builtin_trap();
    flashmat::PhotoOptions options;
    options.output_size = 32;
    options.max_pixels = 4'000'000;
    flashmat::PreparedPhoto photo = flashmat::prepare_photo(bytes, options);
    if (photo.linear.cols != 32 || photo.linear.rows != 32) __builtin_trap();
  } catch (const flashmat::Error&) {
  }
  return 0;
}
