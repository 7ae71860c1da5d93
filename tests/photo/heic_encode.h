// A real HEIC file from an image, with libheif's HEVC encoder, for the photo and service tests.
#pragma once

#include <libheif/heif.h>

#include <cstring>
#include <opencv2/imgproc.hpp>
#include <vector>

namespace flashmat::test {

inline heif_error append_to_vector(heif_context*, const void* data, size_t size, void* out) {
  auto* bytes = static_cast<std::vector<uint8_t>*>(out);
  bytes->insert(bytes->end(), static_cast<const uint8_t*>(data),
                static_cast<const uint8_t*>(data) + size);
  return heif_error{heif_error_Ok, heif_suberror_Unspecified, "ok"};
}

// `bgr` (CV_8UC3) as HEVC at quality 95, stored with `orientation` as HEIF's own irot/imir
// (EXIF numbering) and with `exif_block` ("Exif\0\0" + TIFF) if given. Empty on failure.
inline std::vector<uint8_t> encode_heic(const cv::Mat& bgr, int orientation = 1,
                                        const std::vector<uint8_t>& exif_block = {}) {
  std::vector<uint8_t> bytes;
  heif_context* ctx = heif_context_alloc();
  heif_image* image = nullptr;
  heif_encoder* encoder = nullptr;
  heif_encoding_options* options = heif_encoding_options_alloc();
  heif_image_handle* handle = nullptr;
  if (heif_image_create(bgr.cols, bgr.rows, heif_colorspace_RGB, heif_chroma_interleaved_RGB,
                        &image).code == heif_error_Ok &&
      heif_image_add_plane(image, heif_channel_interleaved, bgr.cols, bgr.rows, 8).code ==
          heif_error_Ok &&
      heif_context_get_encoder_for_format(ctx, heif_compression_HEVC, &encoder).code ==
          heif_error_Ok) {
    int stride = 0;
    uint8_t* plane = heif_image_get_plane(image, heif_channel_interleaved, &stride);
    cv::Mat rgb;
    cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
    for (int y = 0; y < rgb.rows; ++y)
      std::memcpy(plane + y * stride, rgb.ptr(y), size_t(rgb.cols) * 3);
    heif_encoder_set_lossy_quality(encoder, 95);
    options->image_orientation = static_cast<heif_orientation>(orientation);
    if (heif_context_encode_image(ctx, image, encoder, options, &handle).code == heif_error_Ok) {
      if (exif_block.size() > 6)
        heif_context_add_exif_metadata(ctx, handle, exif_block.data() + 6,
                                       int(exif_block.size() - 6));
      heif_writer writer{1, append_to_vector};
      if (heif_context_write(ctx, &writer, &bytes).code != heif_error_Ok) bytes.clear();
    }
  }
  if (handle) heif_image_handle_release(handle);
  heif_encoding_options_free(options);
  if (encoder) heif_encoder_release(encoder);
  if (image) heif_image_release(image);
  heif_context_free(ctx);
  return bytes;
}

}  // namespace flashmat::test
