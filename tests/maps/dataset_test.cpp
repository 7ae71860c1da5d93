// The paper's dataset format: five tiles per PNG, and the folder listing over such files.
#include <gtest/gtest.h>

#include <fstream>

#include "flashmat/maps/map_io.h"
#include "maps_test_util.h"

namespace flashmat {
namespace {

using test::error_code_of;
using test::max_abs_diff;

DatasetSample random_sample(int64_t side, uint64_t seed) {
  DatasetSample sample;
  sample.maps = test::random_maps(side, side, seed);
  at::Generator gen = at::detail::createCPUGenerator(seed + 100);
  sample.input = at::empty({1, 3, side, side}).uniform_(0.0, 1.0, gen);
  return sample;
}

TEST(Dataset, RoundTripErrorBounds) {
  at::set_num_threads(2);
  const DatasetSample sample = random_sample(16, 1);
  test::ScratchDir dir;
  write_dataset_sample(dir.path() / "s.png", sample);
  const DatasetSample back = read_dataset_sample(dir.path() / "s.png");
  back.maps.check();
  ASSERT_EQ(back.input.sizes(), sample.input.sizes());
  EXPECT_EQ(back.maps.height(), 16);
  EXPECT_LE(max_abs_diff(back.input, sample.input), 2.4 * 0.5 / 255);  // through sRGB
  EXPECT_LE(max_abs_diff(back.maps.diffuse, sample.maps.diffuse), 0.5 / 255 + 1e-6);
  EXPECT_LE(max_abs_diff(back.maps.specular, sample.maps.specular), 0.5 / 255 + 1e-6);
  EXPECT_LE(max_abs_diff(back.maps.roughness, sample.maps.roughness), 0.5 / 255 + 1e-6);
  EXPECT_LE(max_abs_diff(back.maps.normal, sample.maps.normal), 2.0 / 255);
  EXPECT_LE(max_abs_diff(back.maps.normal.norm(2, 1), at::ones({1, 16, 16})), 1e-5);

  DatasetOptions sixteen;
  sixteen.bit_depth = 16;
  const DatasetSample fine = decode_dataset_sample(encode_dataset_sample(sample, sixteen));
  EXPECT_LE(max_abs_diff(fine.maps.diffuse, sample.maps.diffuse), 0.5 / 65535 + 1e-7);
  EXPECT_LE(max_abs_diff(fine.input, sample.input), 2.4 * 0.5 / 65535 + 1e-6);
}

TEST(Dataset, TileLayoutOnDisk) {
  const DatasetSample sample = random_sample(8, 2);
  const at::Tensor strip = decode_png(encode_dataset_sample(sample));
  ASSERT_EQ(strip.size(0), 3);
  ASSERT_EQ(strip.size(1), 8);
  ASSERT_EQ(strip.size(2), 40);
  auto tile = [&](int i) { return strip.narrow(2, 8 * i, 8); };
  const double step = 0.5 / 255 + 1e-6;
  EXPECT_LE(max_abs_diff(tile(0), linear_to_srgb(sample.input[0])), step);  // input: sRGB
  EXPECT_LE(max_abs_diff(tile(1), (sample.maps.normal[0] + 1) / 2), step);  // normal: (n+1)/2
  EXPECT_LE(max_abs_diff(tile(2), sample.maps.diffuse[0]), step);           // albedo: linear
  EXPECT_LE(max_abs_diff(tile(3), sample.maps.roughness[0].expand({3, -1, -1})), step);  // grey RGB
  EXPECT_LE(max_abs_diff(tile(4), sample.maps.specular[0]), step);
}

TEST(Dataset, WrongShapesAreRefused) {
  // Four tiles instead of five.
  const std::vector<uint8_t> four = encode_png(at::zeros({3, 8, 32}));
  EXPECT_EQ(error_code_of([&] { decode_dataset_sample(four); }), ErrorCode::kCorruptImage);
  const std::vector<uint8_t> grey_square = encode_png(at::zeros({1, 8, 8}));
  EXPECT_EQ(error_code_of([&] { decode_dataset_sample(grey_square); }), ErrorCode::kCorruptImage);
  const std::string text = "not a dataset sample";
  EXPECT_EQ(error_code_of([&] {
              decode_dataset_sample({text.begin(), text.end()});
            }),
            ErrorCode::kNotAnImage);

  DatasetSample wide = random_sample(8, 3);
  wide.maps = test::random_maps(8, 12, 3);
  wide.input = at::zeros({1, 3, 8, 12});
  EXPECT_EQ(error_code_of([&] { encode_dataset_sample(wide); }), ErrorCode::kInvalidArgument);
  DatasetSample mismatched = random_sample(8, 4);
  mismatched.input = at::zeros({1, 3, 16, 16});
  EXPECT_EQ(error_code_of([&] { encode_dataset_sample(mismatched); }), ErrorCode::kInvalidArgument);
}

TEST(DatasetFolder, ListsPngFilesSortedAndLoadsThem) {
  test::ScratchDir dir;
  write_dataset_sample(dir.path() / "b.png", random_sample(8, 5));
  write_dataset_sample(dir.path() / "a.PNG", random_sample(8, 6));
  write_dataset_sample(dir.path() / "c.png", random_sample(8, 7));
  std::ofstream(dir.path() / "notes.txt") << "not an image";
  std::filesystem::create_directories(dir.path() / "sub.png");  // a folder, not a file

  const DatasetFolder folder(dir.path());
  ASSERT_EQ(folder.size(), 3u);
  EXPECT_EQ(folder.path(0).filename(), "a.PNG");
  EXPECT_EQ(folder.path(1).filename(), "b.png");
  EXPECT_EQ(folder.path(2).filename(), "c.png");
  const DatasetSample first = folder.load(0);
  EXPECT_LE(max_abs_diff(first.maps.diffuse, random_sample(8, 6).maps.diffuse), 0.5 / 255 + 1e-6);
  EXPECT_EQ(error_code_of([&] { folder.load(3); }), ErrorCode::kInvalidArgument);
}

TEST(DatasetFolder, ErrorPaths) {
  test::ScratchDir dir;
  EXPECT_EQ(error_code_of([&] { DatasetFolder(dir.path() / "missing"); }), ErrorCode::kIoError);
  std::ofstream(dir.path() / "file.txt") << "x";
  EXPECT_EQ(error_code_of([&] { DatasetFolder(dir.path() / "file.txt"); }), ErrorCode::kIoError);
  EXPECT_EQ(DatasetFolder(dir.path()).size(), 0u);

  std::ofstream(dir.path() / "broken.png") << "definitely not png data";
  write_png(dir.path() / "square.png", at::zeros({3, 8, 8}));
  const DatasetFolder folder(dir.path());
  ASSERT_EQ(folder.size(), 2u);
  EXPECT_EQ(error_code_of([&] { folder.load(0); }), ErrorCode::kNotAnImage);
  try {
    folder.load(1);
    ADD_FAILURE() << "a square PNG is not a dataset sample";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kCorruptImage);
    EXPECT_NE(std::string(e.what()).find("square.png"), std::string::npos) << e.what();
  }
  EXPECT_EQ(error_code_of([&] { read_dataset_sample(dir.path() / "gone.png"); }),
            ErrorCode::kIoError);
}

}  // namespace
}  // namespace flashmat
