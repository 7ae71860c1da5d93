// EXIF: orientation applied, 35 mm-equivalent focal length used for the crop, bad EXIF ignored.
#include <gtest/gtest.h>

#include <cmath>

#include "flashmat/photo/photo.h"
#include "photo_test_images.h"

namespace flashmat {
namespace {

// 160 wide, 120 tall; top half red, bottom half green (BGR storage).
std::vector<uint8_t> halves_jpeg() {
  cv::Mat bgr(120, 160, CV_8UC3, cv::Scalar(0, 255, 0));
  bgr(cv::Rect(0, 0, 160, 60)).setTo(cv::Scalar(0, 0, 255));
  return test::encode(bgr, ".jpg", {cv::IMWRITE_JPEG_QUALITY, 95});
}

bool is_red(const cv::Vec3f& rgb) { return rgb[0] > 0.8f && rgb[1] < 0.2f; }
bool is_green(const cv::Vec3f& rgb) { return rgb[1] > 0.8f && rgb[0] < 0.2f; }

TEST(Exif, OrientationSixRotatesClockwiseAndFocalLengthSetsTheFov) {
  const auto bytes = test::splice_exif(halves_jpeg(), test::make_exif_block(6, 28));
  PhotoOptions options;
  options.output_size = 32;
  const PreparedPhoto photo = prepare_photo(bytes, options);
  EXPECT_EQ(photo.info.exif_orientation, 6);
  EXPECT_EQ(photo.info.width, 120);  // portrait after rotation
  EXPECT_EQ(photo.info.height, 160);
  EXPECT_EQ(photo.info.fov_source, "exif");
  ASSERT_TRUE(photo.info.exif_focal_length_35mm.has_value());
  EXPECT_DOUBLE_EQ(*photo.info.exif_focal_length_35mm, 28.0);
  EXPECT_NEAR(photo.info.fov_degrees, 2 * std::atan(18.0 / 28.0) * 180 / M_PI, 1e-9);
  // Stored top (red) ends on the right after a clockwise turn; bottom (green) on the left.
  const cv::Mat& out = photo.linear;
  for (int y = 0; y < 32; y += 8) {
    EXPECT_TRUE(is_green(out.at<cv::Vec3f>(y, 2))) << y;
    EXPECT_TRUE(is_red(out.at<cv::Vec3f>(y, 29))) << y;
  }
}

TEST(Exif, EveryOrientationPutsTheStoredTopWhereTheStandardSays) {
  // Where the stored top edge (red) lands on screen for each orientation.
  enum Side { kTop, kBottom, kLeft, kRight };
  const Side expected[9] = {kTop, kTop, kTop, kBottom, kBottom, kLeft, kRight, kRight, kLeft};
  for (int o = 1; o <= 8; ++o) {
    PhotoInfo info;
    const cv::Mat rgb = decode_image(test::splice_exif(halves_jpeg(), test::make_exif_block(o, 0)),
                                     1'000'000, &info);
    EXPECT_EQ(info.exif_orientation, o);
    const int w = rgb.cols, h = rgb.rows;
    EXPECT_EQ(w, o >= 5 ? 120 : 160) << o;
    cv::Vec3f probe;
    switch (expected[o]) {
      case kTop: probe = rgb.at<cv::Vec3f>(5, w / 2); break;
      case kBottom: probe = rgb.at<cv::Vec3f>(h - 5, w / 2); break;
      case kLeft: probe = rgb.at<cv::Vec3f>(h / 2, 5); break;
      case kRight: probe = rgb.at<cv::Vec3f>(h / 2, w - 5); break;
    }
    EXPECT_TRUE(is_red(probe)) << "orientation " << o;
  }
}

TEST(Exif, OptionsOverrideExif) {
  const auto bytes = test::splice_exif(halves_jpeg(), test::make_exif_block(1, 28));
  PhotoOptions options;
  options.output_size = 32;
  options.focal_length_35mm = 18.0;
  PreparedPhoto photo = prepare_photo(bytes, options);
  EXPECT_EQ(photo.info.fov_source, "focal-length");
  EXPECT_NEAR(photo.info.fov_degrees, 90.0, 1e-9);
  options.fov_degrees = 80.0;  // wins over the focal length too
  photo = prepare_photo(bytes, options);
  EXPECT_EQ(photo.info.fov_source, "fov");
  EXPECT_DOUBLE_EQ(photo.info.fov_degrees, 80.0);
}

TEST(Exif, MissingOrBrokenExifFallsBackToDefaults) {
  PhotoOptions options;
  options.output_size = 32;
  PreparedPhoto photo = prepare_photo(halves_jpeg(), options);
  EXPECT_EQ(photo.info.exif_orientation, 1);
  EXPECT_EQ(photo.info.fov_source, "default");
  EXPECT_DOUBLE_EQ(photo.info.fov_degrees, kDefaultPhoneFovDegrees);

  // Out-of-range orientation, and an EXIF block cut in the middle of its IFD.
  photo = prepare_photo(test::splice_exif(halves_jpeg(), test::make_exif_block(42, 0)), options);
  EXPECT_EQ(photo.info.exif_orientation, 1);
  std::vector<uint8_t> broken = test::make_exif_block(6, 28);
  broken.resize(20);
  photo = prepare_photo(test::splice_exif(halves_jpeg(), broken), options);
  EXPECT_EQ(photo.info.fov_source, "default");
}

TEST(Exif, PngExifChunkIsRead) {
  // eXIf holds the TIFF structure without the "Exif\0\0" prefix.
  const cv::Mat bgr(40, 60, CV_8UC3, cv::Scalar(1, 2, 3));
  const auto png = test::splice_png_exif(test::encode(bgr, ".png"), test::make_exif_block(8, 50));
  PhotoInfo info;
  const cv::Mat rgb = decode_image(png, 1'000'000, &info);
  EXPECT_EQ(info.exif_orientation, 8);
  EXPECT_EQ(rgb.cols, 40);
  ASSERT_TRUE(info.exif_focal_length_35mm.has_value());
  EXPECT_DOUBLE_EQ(*info.exif_focal_length_35mm, 50.0);
}

// The stored image that displays as `shown` under EXIF orientation o.
cv::Mat store_for_orientation(const cv::Mat& shown, int o) {
  cv::Mat stored;
  switch (o) {
    case 2: cv::flip(shown, stored, 1); break;
    case 3: cv::flip(shown, stored, -1); break;
    case 4: cv::flip(shown, stored, 0); break;
    case 5: cv::transpose(shown, stored); break;
    case 6: cv::rotate(shown, stored, cv::ROTATE_90_COUNTERCLOCKWISE); break;
    case 7:
      cv::transpose(shown, stored);
      cv::flip(stored, stored, -1);
      break;
    case 8: cv::rotate(shown, stored, cv::ROTATE_90_CLOCKWISE); break;
    default: stored = shown.clone(); break;
  }
  return stored;
}

TEST(Exif, CroppingBeforeOrientingMatchesOrientingFirst) {
  // Noise with odd margins around the crop, where an off-by-one in the mapping would show.
  cv::Mat shown(121, 163, CV_8UC3);
  cv::randu(shown, cv::Scalar::all(0), cv::Scalar::all(256));
  PhotoOptions options;
  options.output_size = 32;
  options.fov_degrees = 80.0;
  const PreparedPhoto expected = prepare_photo(test::encode(shown, ".png"), options);
  for (int o = 1; o <= 8; ++o) {
    const auto bytes = test::splice_png_exif(test::encode(store_for_orientation(shown, o), ".png"),
                                             test::make_exif_block(o, 0));
    const PreparedPhoto got = prepare_photo(bytes, options);
    EXPECT_EQ(got.info.width, 163) << o;
    EXPECT_EQ(got.info.crop_side, expected.info.crop_side) << o;
    EXPECT_LE(cv::norm(got.linear, expected.linear, cv::NORM_INF), 1e-5) << "orientation " << o;
  }
}

}  // namespace
}  // namespace flashmat
