// HEIC uploads (heif_decode.cpp): real HEIC files made here with libheif's HEVC encoder,
// decoded with their own rotation, their EXIF focal length read, their size bounded before
// any pixel is decoded, and damaged or foreign ISO-media files refused.
#include <gtest/gtest.h>
#include <sys/resource.h>

#include <fstream>
#include <iterator>
#include <opencv2/imgproc.hpp>

#include "flashmat/base/error.h"
#include "flashmat/photo/photo.h"
#include "heic_encode.h"
#include "photo_test_images.h"

namespace flashmat {
namespace {

using test::error_code_of;

cv::Mat pattern_bgr(int width, int height) {
  cv::Mat image(height, width, CV_8UC3);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
      image.at<cv::Vec3b>(y, x) = {uint8_t(40 + x * 180 / (width - 1)),
                                   uint8_t(40 + y * 180 / (height - 1)), 128};
  return image;
}

// Mean absolute difference of two float RGB images, in [0, 1].
double mean_difference(const cv::Mat& a, const cv::Mat& b) {
  cv::Mat d;
  cv::absdiff(a, b, d);
  const cv::Scalar m = cv::mean(d);
  return (m[0] + m[1] + m[2]) / 3;
}

cv::Mat as_float_rgb(const cv::Mat& bgr) {
  cv::Mat rgb, f;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  rgb.convertTo(f, CV_32FC3, 1.0 / 255);
  return f;
}

TEST(Heic, DecodesWithItsSizeAndPixels) {
  const cv::Mat bgr = pattern_bgr(64, 48);
  const std::vector<uint8_t> heic = test::encode_heic(bgr);
  const ImageHeader header = read_image_header(heic);
  EXPECT_EQ(header.format, "heif");
  EXPECT_EQ(header.width, 64);
  EXPECT_EQ(header.height, 48);
  PhotoInfo info;
  const cv::Mat rgb = decode_image(heic, 1'000'000, &info);
  EXPECT_EQ(info.format, "heif");
  ASSERT_EQ(rgb.cols, 64);
  ASSERT_EQ(rgb.rows, 48);
  EXPECT_LT(mean_difference(rgb, as_float_rgb(bgr)), 0.03);  // lossy, but the same picture
}

TEST(Heic, ItsOwnRotationIsAppliedAndExifOrientationIgnored) {
  const cv::Mat bgr = pattern_bgr(192, 144);
  // Stored turned: irot says "rotate 90 clockwise to display"; a contradicting EXIF
  // orientation (8) must not be applied on top. The EXIF focal length is still read.
  const std::vector<uint8_t> heic = test::encode_heic(bgr, 6, test::make_exif_block(8, 26));
  PhotoInfo info;
  const cv::Mat rgb = decode_image(heic, 1'000'000, &info);
  ASSERT_EQ(rgb.cols, 144);
  ASSERT_EQ(rgb.rows, 192);
  EXPECT_EQ(info.width, 144);
  EXPECT_EQ(info.height, 192);
  EXPECT_EQ(info.exif_orientation, 1);
  ASSERT_TRUE(info.exif_focal_length_35mm.has_value());
  EXPECT_EQ(*info.exif_focal_length_35mm, 26);
  cv::Mat turned;
  cv::rotate(bgr, turned, cv::ROTATE_90_CLOCKWISE);
  EXPECT_LT(mean_difference(rgb, as_float_rgb(turned)), 0.03);

  // And the preparation uses that focal length for the crop.
  PhotoOptions options;
  options.output_size = 32;
  const PreparedPhoto prepared = prepare_photo(heic, options);
  EXPECT_EQ(prepared.info.fov_source, "exif");
  EXPECT_EQ(prepared.linear.cols, 32);
}

TEST(Heic, SizeIsBoundedBeforeDecoding) {
  const std::vector<uint8_t> heic = test::encode_heic(pattern_bgr(64, 48));
  EXPECT_EQ(error_code_of([&] { decode_image(heic, 64 * 48 - 1); }), ErrorCode::kImageTooLarge);
}

std::vector<uint8_t> read_seed(const std::string& name) {
  const std::string path = std::string(FLASHMAT_SOURCE_DIR) + "/fuzz/seeds/photo/" + name;
  std::ifstream in(path, std::ios::binary);
  EXPECT_TRUE(in) << path;
  return {(std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>()};
}

// Peak RSS growth (KiB) while `decode_image` refuses `bytes` with `expected`.
long refused_with_peak_growth(const std::vector<uint8_t>& bytes, ErrorCode expected) {
  rusage before{}, after{};
  getrusage(RUSAGE_SELF, &before);
  EXPECT_EQ(error_code_of([&] { decode_image(bytes); }), expected);
  getrusage(RUSAGE_SELF, &after);
  return after.ru_maxrss - before.ru_maxrss;
}

// Found by the photo fuzzer: a 500-byte file whose grid image declares 24x32 pixels (ispe)
// while its grid descriptor asks for gigapixels; libheif allocated ~2.4 GB for it before the
// decode was bounded by the declared size.
TEST(Heic, AGridLargerThanItsDeclaredSizeIsRefusedWithoutAllocatingIt) {
  const std::vector<uint8_t> bomb = read_seed("grid-bomb.heic");
  ASSERT_LT(bomb.size(), 1024u);
  const ImageHeader header = read_image_header(bomb);
  EXPECT_LE(int64_t(header.width) * header.height, 64 * 64);
  EXPECT_LT(refused_with_peak_growth(bomb, ErrorCode::kCorruptImage), 256 * 1024)
      << "peak RSS grew (KiB)";
}

// Found by the fuzzer in CI after the bound above: the grid declares 24x32288 (rotated), under
// the pixel limit, and its descriptor 26228x31088, each side under the declared longer side:
// libheif bounds sides, not area, and allocated 3 x 815 MB. Elongated HEICs are refused.
TEST(Heic, AnElongatedGridIsRefusedWithoutAllocatingIt) {
  const std::vector<uint8_t> bomb = read_seed("grid-bomb-elongated.heic");
  ASSERT_LT(bomb.size(), 1024u);
  EXPECT_LT(refused_with_peak_growth(bomb, ErrorCode::kUnsupported), 256 * 1024)
      << "peak RSS grew (KiB)";
  try {
    decode_image(bomb);
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("more elongated than 4:1"), std::string::npos) << e.what();
  }
}

// Ordinary aspect ratios, portrait and landscape, up to 4:1 still decode.
TEST(Heic, AspectRatiosUpToFourToOneDecode) {
  for (const cv::Size size : {cv::Size(128, 32), cv::Size(32, 128), cv::Size(96, 64)}) {
    const std::vector<uint8_t> heic = test::encode_heic(pattern_bgr(size.width, size.height));
    const cv::Mat image = decode_image(heic);
    EXPECT_EQ(image.size(), size);
  }
  const std::vector<uint8_t> wide = test::encode_heic(pattern_bgr(136, 32));
  EXPECT_EQ(error_code_of([&] { decode_image(wide); }), ErrorCode::kUnsupported);
}

TEST(Heic, DamagedOrForeignFilesAreRefused) {
  const std::vector<uint8_t> heic = test::encode_heic(pattern_bgr(64, 48));
  for (double fraction : {0.9, 0.5}) {
    const std::vector<uint8_t> cut(heic.begin(), heic.begin() + size_t(heic.size() * fraction));
    const auto code = error_code_of([&] { decode_image(cut); });
    EXPECT_TRUE(code == ErrorCode::kCorruptImage || code == ErrorCode::kNotAnImage) << fraction;
  }
  // An MP4's header: ISO media, not an image.
  std::vector<uint8_t> mp4 = {0, 0, 0, 24, 'f', 't', 'y', 'p', 'm', 'p', '4', '2', 0, 0, 0, 0,
                              'm', 'p', '4', '2', 'i', 's', 'o', 'm'};
  mp4.resize(200, 0);
  EXPECT_EQ(error_code_of([&] { decode_image(mp4); }), ErrorCode::kNotAnImage);
}

}  // namespace
}  // namespace flashmat
