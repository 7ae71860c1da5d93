// PNG pixels through libpng itself rather than cv::imdecode: OpenCV leaves libpng's default
// warning handler in place, which prints ("libpng warning: iCCP: known incorrect sRGB
// profile", CRC errors in ancillary chunks) straight to stderr, into the middle of the
// server's JSON-lines log. Here warnings are dropped (the pixels are still good) and errors
// become kCorruptImage with libpng's message.
#include <png.h>

#include <csetjmp>
#include <cstring>
#include <string>
#include <vector>

#include "flashmat/base/error.h"
#include "photo_internal.h"

namespace flashmat::photo_detail {
namespace {

struct ReadState {
  const std::vector<uint8_t>* bytes;
  size_t offset = 0;
  char message[256] = {0};
};

void on_error(png_structp png, png_const_charp message) {
  auto* state = static_cast<ReadState*>(png_get_error_ptr(png));
  std::strncpy(state->message, message, sizeof state->message - 1);
  png_longjmp(png, 1);
}

void on_warning(png_structp, png_const_charp) {}

void on_read(png_structp png, png_bytep out, png_size_t length) {
  auto* state = static_cast<ReadState*>(png_get_io_ptr(png));
  if (state->offset + length > state->bytes->size()) png_error(png, "the data ends early");
  std::memcpy(out, state->bytes->data() + state->offset, length);
  state->offset += length;
}

}  // namespace

cv::Mat decode_png_pixels(const std::vector<uint8_t>& bytes) {
  ReadState state;
  state.bytes = &bytes;
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &state, on_error, on_warning);
  if (!png) throw Error(ErrorCode::kCorruptImage, "PNG image failed to decode: out of memory");
  png_infop info = png_create_info_struct(png);
  // Allocated before setjmp: nothing with a destructor may be created between setjmp and the
  // longjmp back to it.
  cv::Mat image;
  std::vector<png_bytep> rows;
  if (!info || setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, info ? &info : nullptr, nullptr);
    throw Error(ErrorCode::kCorruptImage,
                std::string("PNG image failed to decode: ") +
                    (state.message[0] ? state.message : "out of memory"));
  }
  png_set_read_fn(png, &state, on_read);
  // The container walk already bounded the size; libpng's own limit must not be lower.
  png_set_user_limits(png, 0x7fffffff, 0x7fffffff);
  png_read_info(png, info);
  const int depth = png_get_bit_depth(png, info);
  const int type = png_get_color_type(png, info);
  // Always 3 channels in BGR order as OpenCV's decoder gives: palette and low-bit grey
  // expanded, grey to RGB, alpha (and tRNS) dropped, 16-bit kept in native byte order.
  if (type == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
  if (type == PNG_COLOR_TYPE_GRAY && depth < 8) png_set_expand_gray_1_2_4_to_8(png);
  if (type == PNG_COLOR_TYPE_GRAY || type == PNG_COLOR_TYPE_GRAY_ALPHA) png_set_gray_to_rgb(png);
  if (type & PNG_COLOR_MASK_ALPHA) png_set_strip_alpha(png);
  if (depth == 16) png_set_swap(png);
  png_set_bgr(png);
  png_set_interlace_handling(png);
  png_read_update_info(png, info);
  const int width = int(png_get_image_width(png, info));
  const int height = int(png_get_image_height(png, info));
  const int channels = png_get_channels(png, info);
  const int out_depth = png_get_bit_depth(png, info);
  if (channels != 3 || (out_depth != 8 && out_depth != 16)) png_error(png, "unsupported pixel format");
  image.create(height, width, out_depth == 16 ? CV_16UC3 : CV_8UC3);
  rows.resize(size_t(height));
  for (int y = 0; y < height; ++y) rows[size_t(y)] = image.ptr<png_byte>(y);
  png_read_image(png, rows.data());
  png_read_end(png, nullptr);
  png_destroy_read_struct(&png, &info, nullptr);
  return image;
}

}  // namespace flashmat::photo_detail
