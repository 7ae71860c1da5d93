// Preparation: crop geometry, linearisation, resize, and option validation.
#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "flashmat/base/capture_geometry.h"
#include "flashmat/base/error.h"
#include "flashmat/photo/photo.h"
#include "photo_test_images.h"

namespace flashmat {
namespace {

using test::error_code_of;

// 16-bit ramp: red encodes the column centre x / width, green the row centre y / height.
std::vector<uint8_t> ramp_png(int width, int height) {
  cv::Mat image(height, width, CV_16UC3);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      image.at<cv::Vec3w>(y, x) = {0,
                                   static_cast<uint16_t>(std::lround((y + 0.5) / height * 65535)),
                                   static_cast<uint16_t>(std::lround((x + 0.5) / width * 65535))};
    }
  }
  return test::encode(image, ".png");
}

double expected_side(int longer, double fov, double target) {
  const double focal = 0.5 * longer / std::tan(fov * M_PI / 360.0);
  return 2.0 * focal * std::tan(target * M_PI / 360.0);
}

TEST(PreparePhoto, CropSideFollowsThePinholeModel) {
  const auto bytes = ramp_png(400, 300);
  PhotoOptions options;
  options.output_size = 64;
  options.input_is_linear = true;
  options.fov_degrees = 90.0;
  PreparedPhoto photo = prepare_photo(bytes, options);
  // f = 200 px, side = 400 tan(25 deg) = 186.5.
  EXPECT_EQ(photo.info.crop_side, 187);
  EXPECT_FALSE(photo.info.crop_clamped);

  options.fov_degrees.reset();
  photo = prepare_photo(bytes, options);
  EXPECT_EQ(photo.info.fov_source, "default");
  EXPECT_EQ(photo.info.crop_side,
            std::lround(expected_side(400, kDefaultPhoneFovDegrees, kTrainingFovDegrees)));
  EXPECT_EQ(photo.info.crop_side, 269);

  // Portrait input: the longer side is now the height; same crop.
  const PreparedPhoto portrait = prepare_photo(ramp_png(300, 400), options);
  EXPECT_EQ(portrait.info.crop_side, 269);
}

TEST(PreparePhoto, CropIsCentredAndResizedByArea) {
  const int width = 400, height = 300, n = 64;
  PhotoOptions options;
  options.output_size = n;
  options.input_is_linear = true;
  options.fov_degrees = 90.0;
  const PreparedPhoto photo = prepare_photo(ramp_png(width, height), options);
  ASSERT_EQ(photo.linear.type(), CV_32FC3);
  ASSERT_EQ(photo.linear.rows, n);
  ASSERT_EQ(photo.linear.cols, n);
  const int side = photo.info.crop_side;
  const double x0 = (width - side) / 2, y0 = (height - side) / 2;
  for (int j = 0; j < n; j += 9) {
    for (int i = 0; i < n; i += 7) {
      const cv::Vec3f p = photo.linear.at<cv::Vec3f>(i, j);
      // The box average of a linear ramp is its value at the box centre.
      EXPECT_NEAR(p[0], (x0 + (j + 0.5) * side / n) / width, 1.5 / width);
      EXPECT_NEAR(p[1], (y0 + (i + 0.5) * side / n) / height, 1.5 / height);
      EXPECT_NEAR(p[2], 0.0f, 1e-6);
    }
  }
}

// The reference pipeline spelled out with OpenCV: decode, crop, linearise, cv::INTER_AREA.
cv::Mat reference_prepare(const std::vector<uint8_t>& bytes, int side, int size) {
  const cv::Mat rgb = decode_image(bytes);
  cv::Mat crop = rgb(cv::Rect((rgb.cols - side) / 2, (rgb.rows - side) / 2, side, side)).clone();
  crop.forEach<cv::Vec3f>([](cv::Vec3f& p, const int*) {
    for (int c = 0; c < 3; ++c) p[c] = srgb_to_linear(p[c]);
  });
  cv::Mat out;
  cv::resize(crop, out, cv::Size(size, size), 0, 0, cv::INTER_AREA);
  return out;
}

TEST(PreparePhoto, MatchesOpenCvAreaResizeOfTheLinearCrop) {
  cv::Mat noise(300, 400, CV_8UC3);
  cv::randu(noise, cv::Scalar::all(0), cv::Scalar::all(256));
  const auto bytes = test::encode(noise, ".png");
  for (int size : {64, 47, 16, 187, 250}) {  // non-integer and integer ratios, equal, enlarging
    PhotoOptions options;
    options.output_size = size;
    options.fov_degrees = 90.0;  // crop side 187
    const PreparedPhoto photo = prepare_photo(bytes, options);
    ASSERT_EQ(photo.info.crop_side, 187);
    EXPECT_LE(cv::norm(photo.linear, reference_prepare(bytes, 187, size), cv::NORM_INF), 2e-5)
        << size;
  }
}

TEST(PreparePhoto, FastDecodeStaysCloseToTheExactPath) {
  // A smooth image, where shrinking sRGB codes in 4x4 blocks barely differs from averaging light.
  cv::Mat bgr(900, 1200, CV_8UC3);
  for (int y = 0; y < bgr.rows; ++y) {
    for (int x = 0; x < bgr.cols; ++x) {
      bgr.at<cv::Vec3b>(y, x) = {static_cast<uint8_t>(x * 255 / 1199),
                                 static_cast<uint8_t>(y * 255 / 899), 100};
    }
  }
  const auto jpeg = test::encode(bgr, ".jpg", {cv::IMWRITE_JPEG_QUALITY, 95});
  PhotoOptions options;
  options.output_size = 64;
  const PreparedPhoto exact = prepare_photo(jpeg, options);
  options.fast_decode = true;
  const PreparedPhoto fast = prepare_photo(jpeg, options);
  EXPECT_EQ(fast.info.crop_side, exact.info.crop_side);
  EXPECT_EQ(fast.info.width, 1200);
  ASSERT_EQ(fast.linear.size(), exact.linear.size());
  EXPECT_LT(cv::norm(fast.linear, exact.linear, cv::NORM_L1) / (64 * 64 * 3), 0.005);
  EXPECT_LT(cv::norm(fast.linear, exact.linear, cv::NORM_INF), 0.03);

  // PNGs are never reduced: identical results.
  const auto png = ramp_png(400, 300);
  options.fast_decode = false;
  const PreparedPhoto png_exact = prepare_photo(png, options);
  options.fast_decode = true;
  EXPECT_EQ(cv::norm(prepare_photo(png, options).linear, png_exact.linear, cv::NORM_INF), 0.0);
}

TEST(PreparePhoto, NarrowCameraUsesTheWholeShorterSide) {
  PhotoOptions options;
  options.output_size = 32;
  options.focal_length_35mm = 36.0;  // 53 degrees, barely wider than the target
  PreparedPhoto photo = prepare_photo(ramp_png(400, 300), options);
  // f = 400 px, side = 800 tan(25 deg) = 373 > 300.
  EXPECT_TRUE(photo.info.crop_clamped);
  EXPECT_EQ(photo.info.crop_side, 300);
  options.focal_length_35mm = 100.0;  // 20 degrees: narrower than the target
  photo = prepare_photo(ramp_png(400, 300), options);
  EXPECT_TRUE(photo.info.crop_clamped);
  EXPECT_EQ(photo.info.crop_side, 300);
}

TEST(PreparePhoto, UndoesTheSrgbCurveUnlessInputIsLinear) {
  const cv::Mat grey(200, 200, CV_8UC3, cv::Scalar(128, 128, 128));
  const auto bytes = test::encode(grey, ".png");
  PhotoOptions options;
  options.output_size = 32;
  PreparedPhoto photo = prepare_photo(bytes, options);
  const cv::Vec3f p = photo.linear.at<cv::Vec3f>(16, 16);
  EXPECT_NEAR(p[0], srgb_to_linear(128 / 255.0f), 1e-6);
  EXPECT_NEAR(p[2], srgb_to_linear(128 / 255.0f), 1e-6);
  options.input_is_linear = true;
  photo = prepare_photo(bytes, options);
  EXPECT_NEAR(photo.linear.at<cv::Vec3f>(3, 30)[1], 128 / 255.0f, 1e-6);
}

TEST(PreparePhoto, TooSmallAfterCropping) {
  const auto bytes = test::encode(cv::Mat(60, 80, CV_8UC3, cv::Scalar::all(90)), ".png");
  EXPECT_EQ(error_code_of([&] { prepare_photo(bytes); }), ErrorCode::kImageTooSmall);
  PhotoOptions options;
  options.min_crop_pixels = 16;
  options.output_size = 16;
  EXPECT_NO_THROW(prepare_photo(bytes, options));
}

TEST(PreparePhoto, InvalidOptionsAreRefused) {
  const auto bytes = test::encode(cv::Mat(300, 300, CV_8UC3, cv::Scalar::all(90)), ".png");
  auto code_with = [&](auto edit) {
    PhotoOptions options;
    edit(options);
    return error_code_of([&] { prepare_photo(bytes, options); });
  };
  EXPECT_EQ(code_with([](PhotoOptions& o) { o.output_size = 15; }), ErrorCode::kInvalidArgument);
  EXPECT_EQ(code_with([](PhotoOptions& o) { o.output_size = 4097; }), ErrorCode::kInvalidArgument);
  // The range is capture_geometry.h's, bounds included, as the API's parameter accepts them.
  EXPECT_EQ(code_with([](PhotoOptions& o) { o.fov_degrees = 0.99; }), ErrorCode::kInvalidArgument);
  EXPECT_EQ(code_with([](PhotoOptions& o) { o.fov_degrees = 179.01; }),
            ErrorCode::kInvalidArgument);
  EXPECT_NE(code_with([](PhotoOptions& o) { o.fov_degrees = kMinFovDegrees; }),
            ErrorCode::kInvalidArgument);
  EXPECT_NE(code_with([](PhotoOptions& o) { o.fov_degrees = kMaxFovDegrees; }),
            ErrorCode::kInvalidArgument);
  EXPECT_EQ(code_with([](PhotoOptions& o) { o.fov_degrees = std::nan(""); }),
            ErrorCode::kInvalidArgument);
  EXPECT_EQ(code_with([](PhotoOptions& o) { o.target_fov_degrees = 0; }),
            ErrorCode::kInvalidArgument);
  EXPECT_EQ(code_with([](PhotoOptions& o) { o.focal_length_35mm = -3; }),
            ErrorCode::kInvalidArgument);
  EXPECT_EQ(code_with([](PhotoOptions& o) { o.focal_length_35mm = 0.01; }),
            ErrorCode::kInvalidArgument);
  EXPECT_EQ(code_with([](PhotoOptions& o) { o.max_pixels = 0; }), ErrorCode::kInvalidArgument);
  // Options are checked before the bytes: a bad option on empty bytes is still invalid-argument.
  PhotoOptions bad;
  bad.output_size = 1;
  EXPECT_EQ(error_code_of([&] { prepare_photo({}, bad); }), ErrorCode::kInvalidArgument);
  EXPECT_EQ(code_with([](PhotoOptions&) {}), std::nullopt);
}

}  // namespace
}  // namespace flashmat
