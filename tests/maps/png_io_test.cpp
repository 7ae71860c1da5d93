// Single-image PNG encoding: precision at 8 and 16 bits, sRGB storage, channel handling, errors.
#include <ATen/ATen.h>
#include <gtest/gtest.h>

#include <fstream>
#include <opencv2/imgcodecs.hpp>

#include "flashmat/maps/map_io.h"
#include "maps_test_util.h"

namespace flashmat {
namespace {

using test::error_code_of;
using test::max_abs_diff;

at::Tensor random_image(int64_t c, int64_t h, int64_t w, uint64_t seed) {
  at::Generator gen = at::detail::createCPUGenerator(seed);
  return at::empty({c, h, w}).uniform_(0.0, 1.0, gen);
}

TEST(PngIo, EightBitRoundTripIsWithinHalfAStep) {
  at::set_num_threads(2);
  for (int64_t c : {1, 3}) {
    const at::Tensor image = random_image(c, 17, 23, 1 + c);
    const at::Tensor back = decode_png(encode_png(image));
    ASSERT_EQ(back.sizes(), image.sizes());
    EXPECT_LE(max_abs_diff(back, image), 0.5 / 255 + 1e-6) << c;
  }
}

TEST(PngIo, SixteenBitRoundTripIsWithinHalfAStep) {
  const at::Tensor image = random_image(3, 19, 11, 7);
  PngOptions options;
  options.bit_depth = 16;
  const at::Tensor back = decode_png(encode_png(image, options));
  EXPECT_LE(max_abs_diff(back, image), 0.5 / 65535 + 1e-7);
  EXPECT_GT(max_abs_diff(decode_png(encode_png(image)), image), 0.5 / 65535 * 10);  // 8-bit is not
}

TEST(PngIo, SrgbStorageEncodesOnWriteAndDecodesOnRead) {
  const at::Tensor linear = random_image(3, 16, 16, 3);
  PngOptions srgb;
  srgb.srgb = true;
  const std::vector<uint8_t> bytes = encode_png(linear, srgb);
  // Raw values are the sRGB encoding; reading with srgb recovers linear values.
  EXPECT_LE(max_abs_diff(decode_png(bytes), linear_to_srgb(linear)), 0.5 / 255 + 1e-6);
  EXPECT_LE(max_abs_diff(decode_png(bytes, srgb), linear), 0.005);  // slope of the curve <= 2.4

  // sRGB storage keeps dark values that 8-bit linear storage rounds away.
  const at::Tensor dark = at::full({1, 4, 4}, 0.0015);
  EXPECT_LT(max_abs_diff(decode_png(encode_png(dark, srgb), srgb), dark), 2e-4);
  EXPECT_GT(max_abs_diff(decode_png(encode_png(dark)), dark), 1e-3);
}

TEST(PngIo, TensorSrgbCurvesMatchTheStandard) {
  const at::Tensor v = at::tensor({0.0f, 0.02f, 0.04045f, 0.5f, 1.0f});
  const at::Tensor expected =
      at::tensor({0.0f, 0.02f / 12.92f, 0.04045f / 12.92f, 0.2140411f, 1.0f});
  EXPECT_LE(max_abs_diff(srgb_to_linear(v), expected), 1e-6);
  const at::Tensor ramp = at::linspace(0.0, 1.0, 1001);
  EXPECT_LE(max_abs_diff(linear_to_srgb(srgb_to_linear(ramp)), ramp), 2e-6);
  // Gradients stay finite at the ends, where pow(x, 1/2.4) alone would give inf.
  const at::Tensor x = at::tensor({0.0f, 1e-9f, 0.5f, 1.0f}).requires_grad_(true);
  linear_to_srgb(x).sum().backward();
  EXPECT_TRUE(at::isfinite(x.grad()).all().item<bool>());
}

TEST(PngIo, ChannelsAreConvertedOnRequest) {
  const at::Tensor grey = random_image(1, 8, 9, 4);
  const at::Tensor as_rgb = decode_png(encode_png(grey), {}, 3);
  ASSERT_EQ(as_rgb.size(0), 3);
  EXPECT_LE(max_abs_diff(as_rgb[2], grey[0]), 0.5 / 255 + 1e-6);
  const at::Tensor colour = random_image(3, 8, 9, 5);
  const at::Tensor as_grey = decode_png(encode_png(colour), {}, 1);
  ASSERT_EQ(as_grey.size(0), 1);
  EXPECT_LE(max_abs_diff(as_grey, colour.mean(0, true)), 0.5 / 255 + 1e-6);
  // RGBA written by another tool: alpha dropped, colour order kept.
  std::vector<uint8_t> rgba;
  cv::imencode(".png", cv::Mat(4, 4, CV_8UC4, cv::Scalar(10, 20, 30, 40)), rgba);
  const at::Tensor read = decode_png(rgba);
  ASSERT_EQ(read.size(0), 3);
  EXPECT_NEAR(read[0][1][1].item<float>(), 30 / 255.0, 1e-6);
  EXPECT_NEAR(read[2][1][1].item<float>(), 10 / 255.0, 1e-6);
}

TEST(PngIo, NanIsWrittenAsZeroAndRangeIsClamped) {
  const at::Tensor image = at::tensor({NAN, -1.0f, 2.0f, 0.5f}).reshape({1, 2, 2});
  const at::Tensor back = decode_png(encode_png(image));
  EXPECT_FLOAT_EQ(back[0][0][0].item<float>(), 0.0f);
  EXPECT_FLOAT_EQ(back[0][0][1].item<float>(), 0.0f);
  EXPECT_FLOAT_EQ(back[0][1][0].item<float>(), 1.0f);
}

TEST(PngIo, BadArgumentsAreRefused) {
  EXPECT_EQ(error_code_of([] { encode_png(at::zeros({2, 4, 4})); }), ErrorCode::kInvalidArgument);
  EXPECT_EQ(error_code_of([] { encode_png(at::zeros({4, 4})); }), ErrorCode::kInvalidArgument);
  EXPECT_EQ(error_code_of([] { encode_png(at::Tensor()); }), ErrorCode::kInvalidArgument);
  PngOptions twelve;
  twelve.bit_depth = 12;
  EXPECT_EQ(error_code_of([&] {
              encode_png(at::zeros({1, 4, 4}), twelve);
            }),
            ErrorCode::kInvalidArgument);
  const std::vector<uint8_t> ok = encode_png(at::zeros({1, 4, 4}));
  EXPECT_EQ(error_code_of([&] { decode_png(ok, {}, 2); }), ErrorCode::kInvalidArgument);
}

TEST(PngIo, BadBytesAreRefused) {
  EXPECT_EQ(error_code_of([] { decode_png({}); }), ErrorCode::kEmptyInput);
  const std::string text = "garbage, not a PNG at all";
  EXPECT_EQ(error_code_of([&] { decode_png({text.begin(), text.end()}); }), ErrorCode::kNotAnImage);
  std::vector<uint8_t> jpeg;
  cv::imencode(".jpg", cv::Mat(8, 8, CV_8UC3, cv::Scalar::all(9)), jpeg);
  EXPECT_EQ(error_code_of([&] { decode_png(jpeg); }), ErrorCode::kNotAnImage);

  const std::vector<uint8_t> png = encode_png(random_image(3, 32, 32, 9));
  const std::vector<uint8_t> cut(png.begin(), png.begin() + png.size() / 2);
  EXPECT_EQ(error_code_of([&] { decode_png(cut); }), ErrorCode::kCorruptImage);
  const std::vector<uint8_t> header_only(png.begin(), png.begin() + 20);
  EXPECT_EQ(error_code_of([&] { decode_png(header_only); }), ErrorCode::kCorruptImage);

  std::vector<uint8_t> bomb = png;  // IHDR claims 65535 x 65535
  for (size_t i = 16; i < 24; ++i) bomb[i] = (i % 4 < 2) ? 0x00 : 0xFF;
  EXPECT_EQ(error_code_of([&] { decode_png(bomb); }), ErrorCode::kImageTooLarge);
  // Sides beyond the format's 2^31 - 1, whose product overflowed int64 (found by
  // fuzz/dataset_fuzz.cpp): corrupt, not a wrapped-around small size.
  std::vector<uint8_t> huge = png;
  for (size_t i = 16; i < 24; ++i) huge[i] = 0xFF;
  EXPECT_EQ(error_code_of([&] { decode_png(huge); }), ErrorCode::kCorruptImage);
}

TEST(PngIo, FilesRoundTripAndMissingFilesAreIoErrors) {
  test::ScratchDir dir;
  const at::Tensor image = random_image(3, 5, 6, 11);
  write_png(dir.path() / "a.png", image);
  EXPECT_LE(max_abs_diff(read_png(dir.path() / "a.png"), image), 0.5 / 255 + 1e-6);
  EXPECT_EQ(error_code_of([&] { read_png(dir.path() / "missing.png"); }), ErrorCode::kIoError);
  EXPECT_EQ(error_code_of([&] { read_png(dir.path()); }), ErrorCode::kIoError);
  EXPECT_EQ(error_code_of([&] { write_png(dir.path() / "no" / "such" / "dir.png", image); }),
            ErrorCode::kIoError);
  std::ofstream(dir.path() / "empty.png").close();
  EXPECT_EQ(error_code_of([&] { read_png(dir.path() / "empty.png"); }), ErrorCode::kEmptyInput);
  try {
    read_png(dir.path() / "missing.png");
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("missing.png"), std::string::npos) << e.what();
  }
}

TEST(JpegIo, EncodesLinearColourAsSrgbCodesInRgbOrder) {
  // Linear (0.5, 0.2, 0.0): sRGB codes ~(188, 124, 0); OpenCV decodes to BGR.
  at::Tensor image = at::empty({3, 16, 16});
  image[0].fill_(0.5);
  image[1].fill_(0.2);
  image[2].fill_(0.0);
  const std::vector<uint8_t> bytes = encode_jpeg(image, 95);
  const cv::Mat bgr = cv::imdecode(bytes, cv::IMREAD_COLOR);
  ASSERT_EQ(bgr.rows, 16);
  const cv::Vec3b px = bgr.at<cv::Vec3b>(8, 8);
  EXPECT_NEAR(px[2], 188, 3);
  EXPECT_NEAR(px[1], 124, 3);
  EXPECT_NEAR(px[0], 0, 3);
  EXPECT_THROW(encode_jpeg(image, 0), Error);
  EXPECT_THROW(encode_jpeg(at::zeros({2, 4, 4})), Error);
}

TEST(FileBytes, ReadsWholeFilesAndNamesThePathOnFailure) {
  const auto path = std::filesystem::temp_directory_path() /
                    ("flashmat_bytes_" + std::to_string(::getpid()) + ".bin");
  { std::ofstream(path, std::ios::binary) << "abc"; }
  EXPECT_EQ(read_file_bytes(path), (std::vector<uint8_t>{'a', 'b', 'c'}));
  std::filesystem::remove(path);
  try {
    read_file_bytes(path);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kIoError);
    EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos);
  }
}

}  // namespace
}  // namespace flashmat
