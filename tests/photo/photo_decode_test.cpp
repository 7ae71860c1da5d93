// Decoding: formats and sample layouts, and every way an upload can be refused.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <functional>

#include "flashmat/base/error.h"
#include "flashmat/photo/photo.h"
#include "photo_test_images.h"

namespace flashmat {
namespace {

using test::encode;
using test::error_code_of;

cv::Mat gradient_bgr(int width, int height) {
  cv::Mat image(height, width, CV_8UC3);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      image.at<cv::Vec3b>(y, x) = {static_cast<uint8_t>(x * 255 / (width - 1)),
                                   static_cast<uint8_t>(y * 255 / (height - 1)), 128};
    }
  }
  return image;
}

TEST(DecodeImage, PngRgbIsExactAndInRgbOrder) {
  const cv::Mat bgr = gradient_bgr(40, 30);
  PhotoInfo info;
  const cv::Mat rgb = decode_image(encode(bgr, ".png"), 1'000'000, &info);
  EXPECT_EQ(info.format, "png");
  EXPECT_EQ(info.width, 40);
  EXPECT_EQ(info.height, 30);
  ASSERT_EQ(rgb.type(), CV_32FC3);
  for (int y = 0; y < 30; y += 7) {
    for (int x = 0; x < 40; x += 9) {
      const cv::Vec3b s = bgr.at<cv::Vec3b>(y, x);
      const cv::Vec3f d = rgb.at<cv::Vec3f>(y, x);
      EXPECT_FLOAT_EQ(d[0], s[2] / 255.0f);
      EXPECT_FLOAT_EQ(d[1], s[1] / 255.0f);
      EXPECT_FLOAT_EQ(d[2], s[0] / 255.0f);
    }
  }
}

TEST(DecodeImage, JpegDecodesCloseToTheSource) {
  cv::Mat bgr(64, 48, CV_8UC3, cv::Scalar(200, 100, 50));
  PhotoInfo info;
  const cv::Mat rgb =
      decode_image(encode(bgr, ".jpg", {cv::IMWRITE_JPEG_QUALITY, 95}), 1'000'000, &info);
  EXPECT_EQ(info.format, "jpeg");
  EXPECT_EQ(rgb.cols, 48);
  EXPECT_EQ(rgb.rows, 64);
  const cv::Vec3f centre = rgb.at<cv::Vec3f>(32, 24);
  EXPECT_NEAR(centre[0], 50 / 255.0, 0.02);
  EXPECT_NEAR(centre[2], 200 / 255.0, 0.02);
}

TEST(DecodeImage, SixteenBitPngKeepsFullPrecision) {
  cv::Mat image(16, 64, CV_16UC3);
  for (int y = 0; y < 16; ++y) {
    for (int x = 0; x < 64; ++x) {
      // Neighbouring values one code apart: an 8-bit path would merge them.
      const uint16_t v = static_cast<uint16_t>(1000 + y * 64 + x);
      image.at<cv::Vec3w>(y, x) = {v, static_cast<uint16_t>(65535 - v), 7};
    }
  }
  const cv::Mat rgb = decode_image(encode(image, ".png"));
  for (int y = 0; y < 16; ++y) {
    for (int x = 0; x < 64; ++x) {
      const cv::Vec3w s = image.at<cv::Vec3w>(y, x);
      const cv::Vec3f d = rgb.at<cv::Vec3f>(y, x);
      ASSERT_NEAR(d[2] * 65535.0, s[0], 0.01);
      ASSERT_NEAR(d[1] * 65535.0, s[1], 0.01);
      ASSERT_NEAR(d[0] * 65535.0, s[2], 0.01);
    }
  }
}

TEST(DecodeImage, GreyIsExpandedToThreeChannels) {
  cv::Mat grey(20, 20, CV_8UC1, cv::Scalar(77));
  const cv::Mat rgb = decode_image(encode(grey, ".png"));
  ASSERT_EQ(rgb.type(), CV_32FC3);
  const cv::Vec3f p = rgb.at<cv::Vec3f>(5, 5);
  EXPECT_FLOAT_EQ(p[0], 77 / 255.0f);
  EXPECT_FLOAT_EQ(p[1], 77 / 255.0f);
  EXPECT_FLOAT_EQ(p[2], 77 / 255.0f);

  cv::Mat grey16(20, 20, CV_16UC1, cv::Scalar(40000));
  EXPECT_NEAR(decode_image(encode(grey16, ".png")).at<cv::Vec3f>(3, 3)[1] * 65535, 40000, 0.01);
}

TEST(DecodeImage, AlphaIsDropped) {
  cv::Mat bgra(10, 12, CV_8UC4, cv::Scalar(10, 20, 30, 0));  // fully transparent
  const cv::Mat rgb = decode_image(encode(bgra, ".png"));
  ASSERT_EQ(rgb.type(), CV_32FC3);
  EXPECT_FLOAT_EQ(rgb.at<cv::Vec3f>(2, 2)[0], 30 / 255.0f);
  EXPECT_FLOAT_EQ(rgb.at<cv::Vec3f>(2, 2)[2], 10 / 255.0f);

  // Grey + alpha (colour type 4), which cv::imencode cannot write.
  std::vector<uint8_t> samples;
  for (int i = 0; i < 8 * 6; ++i) samples.insert(samples.end(), {static_cast<uint8_t>(i), 255});
  const cv::Mat ga = decode_image(test::make_png(8, 6, 4, samples, 16));
  ASSERT_EQ(ga.rows, 6);
  ASSERT_EQ(ga.cols, 8);
  EXPECT_FLOAT_EQ(ga.at<cv::Vec3f>(1, 3)[0], 11 / 255.0f);
  EXPECT_FLOAT_EQ(ga.at<cv::Vec3f>(1, 3)[2], 11 / 255.0f);
}

TEST(DecodeImage, JpegVariantsDecode) {
  const cv::Mat bgr = gradient_bgr(96, 80);
  const std::vector<std::vector<int>> variants = {{cv::IMWRITE_JPEG_PROGRESSIVE, 1},
                                                  {cv::IMWRITE_JPEG_RST_INTERVAL, 2},
                                                  {cv::IMWRITE_JPEG_QUALITY, 20}};
  for (const auto& params : variants) {
    const cv::Mat rgb = decode_image(encode(bgr, ".jpg", params));
    EXPECT_EQ(rgb.cols, 96);
    EXPECT_NEAR(rgb.at<cv::Vec3f>(40, 48)[2], bgr.at<cv::Vec3b>(40, 48)[0] / 255.0, 0.05);
  }
  // Some phones append data after the end-of-image marker; it is ignored.
  std::vector<uint8_t> trailer = encode(bgr, ".jpg");
  trailer.insert(trailer.end(), 100, 0x42);
  EXPECT_EQ(decode_image(trailer).rows, 80);
}

TEST(ImageHeader, ReadsDeclaredSize) {
  const ImageHeader png = read_image_header(encode(gradient_bgr(33, 17), ".png"));
  EXPECT_EQ(png.format, "png");
  EXPECT_EQ(png.width, 33);
  EXPECT_EQ(png.height, 17);
  const ImageHeader jpeg = read_image_header(encode(gradient_bgr(33, 17), ".jpg"));
  EXPECT_EQ(jpeg.format, "jpeg");
  EXPECT_EQ(jpeg.width, 33);
  EXPECT_EQ(jpeg.height, 17);
}

TEST(DecodeErrors, EmptyAndUnknownBytes) {
  EXPECT_EQ(error_code_of([] { decode_image({}); }), ErrorCode::kEmptyInput);
  EXPECT_EQ(error_code_of([] { prepare_photo({}); }), ErrorCode::kEmptyInput);
  const std::string text = "definitely not an image";
  EXPECT_EQ(error_code_of([&] {
              decode_image({text.begin(), text.end()});
            }),
            ErrorCode::kNotAnImage);
  const std::vector<uint8_t> gif = {'G', 'I', 'F', '8', '9', 'a', 1, 0, 1, 0, 0, 0, 0};
  EXPECT_EQ(error_code_of([&] { decode_image(gif); }), ErrorCode::kNotAnImage);
  // A HEIC's first box and nothing else: a HEIC, truncated (heif_test.cpp has whole ones).
  const std::vector<uint8_t> heic = {0, 0, 0, 24, 'f', 't', 'y', 'p', 'h', 'e', 'i', 'c'};
  EXPECT_EQ(error_code_of([&] { decode_image(heic); }), ErrorCode::kCorruptImage);
  EXPECT_EQ(error_code_of([] { decode_image({0xFF}); }), ErrorCode::kNotAnImage);
}

TEST(DecodeErrors, TruncatedJpegIsRefused) {
  const std::vector<uint8_t> jpeg = encode(gradient_bgr(120, 90), ".jpg");
  for (double fraction : {0.9, 0.5, 0.1}) {
    const std::vector<uint8_t> cut(jpeg.begin(), jpeg.begin() + size_t(jpeg.size() * fraction));
    EXPECT_EQ(error_code_of([&] { decode_image(cut); }), ErrorCode::kCorruptImage) << fraction;
  }
  // Only the last two bytes (the end-of-image marker) missing: OpenCV alone would accept it.
  const std::vector<uint8_t> no_eoi(jpeg.begin(), jpeg.end() - 2);
  EXPECT_EQ(error_code_of([&] { decode_image(no_eoi); }), ErrorCode::kCorruptImage);
  const std::vector<uint8_t> only_soi = {0xFF, 0xD8, 0xFF};
  EXPECT_EQ(error_code_of([&] { decode_image(only_soi); }), ErrorCode::kCorruptImage);
}

TEST(DecodeErrors, TruncatedOrDamagedPngIsRefused) {
  const std::vector<uint8_t> png = encode(gradient_bgr(120, 90), ".png");
  for (double fraction : {0.95, 0.5, 0.05}) {
    const std::vector<uint8_t> cut(png.begin(), png.begin() + size_t(png.size() * fraction));
    EXPECT_EQ(error_code_of([&] { decode_image(cut); }), ErrorCode::kCorruptImage) << fraction;
  }
  // Damaged compressed data with the chunk structure intact: the decoder must notice.
  std::vector<uint8_t> damaged = png;
  for (size_t i = 60; i < 90; ++i) damaged[i] ^= 0x5A;
  EXPECT_EQ(error_code_of([&] { decode_image(damaged); }), ErrorCode::kCorruptImage);
  // Zero width in IHDR.
  EXPECT_EQ(error_code_of([] {
              decode_image(test::make_png(0, 4, 0, {1, 2, 3, 4}, 1));
            }),
            ErrorCode::kCorruptImage);
}

TEST(DecodeErrors, JpegGarbageAfterTheMarkerIsCorrupt) {
  std::vector<uint8_t> bytes = {0xFF, 0xD8, 0xFF, 0xDB, 0x00, 0x43};
  bytes.resize(40, 0x11);  // a DQT segment cut short
  EXPECT_EQ(error_code_of([&] { decode_image(bytes); }), ErrorCode::kCorruptImage);
}

TEST(DecodeErrors, PngBombIsRefusedFromItsHeader) {
  // A few hundred bytes declaring 100000 x 100000 pixels (30 GB of RGB).
  const std::vector<uint8_t> bomb =
      test::make_png(100000, 100000, 2, std::vector<uint8_t>(300, 0), 300);
  EXPECT_LT(bomb.size(), 1000u);
  const ImageHeader header = read_image_header(bomb);
  EXPECT_EQ(header.width, 100000);
  EXPECT_EQ(error_code_of([&] { decode_image(bomb); }), ErrorCode::kImageTooLarge);
  EXPECT_EQ(error_code_of([&] { prepare_photo(bomb); }), ErrorCode::kImageTooLarge);
}

TEST(DecodeErrors, JpegBombIsRefusedFromItsHeader) {
  std::vector<uint8_t> bomb = encode(gradient_bgr(16, 16), ".jpg");
  const size_t at = test::jpeg_sof_size_offset(bomb);
  ASSERT_GT(at, 0u);
  bomb[at] = bomb[at + 1] = bomb[at + 2] = bomb[at + 3] = 0xFF;  // 65535 x 65535
  EXPECT_EQ(read_image_header(bomb).height, 65535);
  EXPECT_EQ(error_code_of([&] { prepare_photo(bomb); }), ErrorCode::kImageTooLarge);
}

TEST(DecodeErrors, JpegWhoseDataEndsBeforeItsDeclaredFrameIsRefused) {
  // A real 640x480 scan under a header that declares 640x4000: libjpeg only warns and pads
  // the missing rows grey; the photo must be refused, not stored flat grey.
  std::vector<uint8_t> jpeg = encode(gradient_bgr(640, 480), ".jpg");
  ASSERT_NO_THROW(prepare_photo(jpeg));
  const size_t at = test::jpeg_sof_size_offset(jpeg);
  ASSERT_GT(at, 0u);
  jpeg[at] = 4000 >> 8;
  jpeg[at + 1] = 4000 & 0xFF;
  EXPECT_EQ(read_image_header(jpeg).height, 4000);
  try {
    prepare_photo(jpeg);
    ADD_FAILURE() << "accepted";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kCorruptImage);
    EXPECT_NE(std::string(e.what()).find("ends before"), std::string::npos) << e.what();
  }
  EXPECT_EQ(error_code_of([&] { decode_image(jpeg); }), ErrorCode::kCorruptImage);
  // Also when libjpeg shrinks while decoding (large photos are prepared that way).
  PhotoOptions small;
  small.output_size = 32;
  EXPECT_EQ(error_code_of([&] { prepare_photo(jpeg, small); }), ErrorCode::kCorruptImage);
}

TEST(DecodeErrors, PixelLimitIsConfigurable) {
  const std::vector<uint8_t> png = encode(gradient_bgr(100, 100), ".png");
  EXPECT_EQ(error_code_of([&] { decode_image(png, 9'999); }), ErrorCode::kImageTooLarge);
  EXPECT_NO_THROW(decode_image(png, 10'000));
  PhotoOptions options;
  options.max_pixels = 5'000;
  EXPECT_EQ(error_code_of([&] { prepare_photo(png, options); }), ErrorCode::kImageTooLarge);
}

// What a decode writes to stderr (libpng's and libjpeg's default handlers print there; the
// server's log is JSON lines on stderr).
std::string stderr_of(const std::function<void()>& f) {
  std::fflush(stderr);
  const int saved = dup(2);
  char path[] = "/tmp/flashmat-stderr-XXXXXX";
  const int fd = mkstemp(path);
  dup2(fd, 2);
  f();
  std::fflush(stderr);
  dup2(saved, 2);
  close(saved);
  std::string text;
  char buf[512];
  lseek(fd, 0, SEEK_SET);
  for (ssize_t n; (n = read(fd, buf, sizeof buf)) > 0;) text.append(buf, size_t(n));
  close(fd);
  unlink(path);
  return text;
}

TEST(DecodeWarnings, PngWarningsStayOutOfStderr) {
  const cv::Mat bgr = gradient_bgr(40, 30);
  const std::vector<uint8_t> png = encode(bgr, ".png");
  // An ancillary chunk with a wrong CRC: libpng warns and skips it, the pixels are fine.
  std::vector<uint8_t> chunk;
  test::png_chunk(chunk, "tEXt", {'a', 0, 'b'});
  chunk[chunk.size() - 1] ^= 0xFF;
  std::vector<uint8_t> damaged(png.begin(), png.begin() + 33);
  damaged.insert(damaged.end(), chunk.begin(), chunk.end());
  damaged.insert(damaged.end(), png.begin() + 33, png.end());
  cv::Mat a, b;
  EXPECT_EQ(stderr_of([&] { a = decode_image(damaged); }), "");
  b = decode_image(png);
  EXPECT_EQ(cv::norm(a, b, cv::NORM_INF), 0.0);
  // Errors are still errors, and silent too.
  std::vector<uint8_t> broken = png;
  for (size_t i = 60; i < 90; ++i) broken[i] ^= 0x5A;
  EXPECT_EQ(stderr_of([&] {
              EXPECT_EQ(error_code_of([&] { decode_image(broken); }), ErrorCode::kCorruptImage);
            }),
            "");
}

}  // namespace
}  // namespace flashmat

