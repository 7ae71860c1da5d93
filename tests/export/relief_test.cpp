// Height, ambient occlusion and tiling (relief.h) on maps with known answers: surfaces whose
// normals are computed analytically, a pit, and a map that does not tile.
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <cmath>
#include <cstring>
#include <random>
#include <string>

#include "flashmat/base/error.h"
#include "flashmat/export/relief.h"

namespace flashmat {
namespace {

// Unit normals of a height field given in plane units (the plane is [-1,1]^2, +y up).
template <typename F>
cv::Mat normals_of(int size, F height, cv::Mat* truth = nullptr) {
  cv::Mat n(size, size, CV_32FC3), z(size, size, CV_32F);
  const double t = 2.0 / size, e = 1e-4;
  for (int r = 0; r < size; ++r)
    for (int c = 0; c < size; ++c) {
      const double x = -1 + (c + 0.5) * t, y = 1 - (r + 0.5) * t;
      const double hx = (height(x + e, y) - height(x - e, y)) / (2 * e);
      const double hy = (height(x, y + e) - height(x, y - e)) / (2 * e);
      cv::Vec3f v(float(-hx), float(-hy), 1.f);
      n.at<cv::Vec3f>(r, c) = v / float(cv::norm(v));
      z.at<float>(r, c) = float(height(x, y));
    }
  if (truth) *truth = z - cv::mean(z)[0];
  return n;
}

// height_from_normals as it was before its W x H cosine-transform solve: two complex DFTs of
// the slopes' 2W x 2H mirror extension, without the Nyquist row and column (which the old
// solve kept, as a (-1)^y stripe pattern). The reference the present one must reproduce.
cv::Mat reference_height_from_normals(const cv::Mat& normals) {
  constexpr double kTwoPi = 2 * 3.14159265358979323846;
  constexpr float kMinNormalZ = 0.1f;
  const int w = normals.cols, h = normals.rows, w2 = 2 * w, h2 = 2 * h;
  // Slopes per texel: along +x (columns) and along +row (down the image, i.e. -y).
  cv::Mat p(h, w, CV_32F), q(h, w, CV_32F);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const cv::Vec3f n = normals.at<cv::Vec3f>(y, x);
      const float nz = std::max(n[2], kMinNormalZ);
      p.at<float>(y, x) = -n[0] / nz * (2.0f / w);
      q.at<float>(y, x) = n[1] / nz * (2.0f / h);
    }
  // Even mirror extension of the height: p flips sign in x-mirrored copies, q in y-mirrored.
  cv::Mat p2(h2, w2, CV_32F), q2(h2, w2, CV_32F);
  for (int y = 0; y < h2; ++y)
    for (int x = 0; x < w2; ++x) {
      const bool mx = x >= w, my = y >= h;
      const int sx = mx ? w2 - 1 - x : x, sy = my ? h2 - 1 - y : y;
      p2.at<float>(y, x) = (mx ? -1.f : 1.f) * p.at<float>(sy, sx);
      q2.at<float>(y, x) = (my ? -1.f : 1.f) * q.at<float>(sy, sx);
    }
  cv::Mat fp, fq;
  cv::dft(p2, fp, cv::DFT_COMPLEX_OUTPUT);
  cv::dft(q2, fq, cv::DFT_COMPLEX_OUTPUT);
  cv::Mat fz(h2, w2, CV_32FC2);
  for (int ky = 0; ky < h2; ++ky) {
    const double wy = kTwoPi * (ky < h2 / 2 ? ky : ky - h2) / h2;
    for (int kx = 0; kx < w2; ++kx) {
      const double wx = kTwoPi * (kx < w2 / 2 ? kx : kx - w2) / w2;
      const double d = wx * wx + wy * wy;
      const cv::Vec2f a = fp.at<cv::Vec2f>(ky, kx), b = fq.at<cv::Vec2f>(ky, kx);
      // P = j wx Z, Q = j wy Z  =>  least squares Z = -j (wx P + wy Q) / (wx^2 + wy^2).
      const double re = wx * a[0] + wy * b[0], im = wx * a[1] + wy * b[1];
      const bool nyquist = kx == w || ky == h;
      fz.at<cv::Vec2f>(ky, kx) =
          d > 0 && !nyquist ? cv::Vec2f(float(im / d), float(-re / d)) : cv::Vec2f(0, 0);
    }
  }
  cv::Mat z2;
  cv::idft(fz, z2, cv::DFT_REAL_OUTPUT | cv::DFT_SCALE);
  cv::Mat z = z2(cv::Rect(0, 0, w, h)).clone();
  z -= cv::mean(z)[0];
  return z;
}

// Unit normals tilted at random, some beyond the steepest slope height_from_normals takes.
cv::Mat random_normals(int width, int height, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> tilt(0.f, 0.6f);
  cv::Mat n(height, width, CV_32FC3);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const cv::Vec3f v(tilt(rng), tilt(rng), 1.f);
      n.at<cv::Vec3f>(y, x) = v / float(cv::norm(v));
    }
  return n;
}

double rms(const cv::Mat& m) { return std::sqrt(cv::mean(m.mul(m))[0]); }

int code_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return int(e.code());
  }
  return -1;
}

TEST(Relief, HeightRecoversAKnownSurface) {
  // A bump, a ramp (not periodic: the mirrored solve must not wrap it) and ripples.
  auto surface = [](double x, double y) {
    return 0.08 * std::exp(-(x * x + y * y) / 0.1) + 0.03 * x - 0.02 * y +
           0.01 * std::sin(9 * x) * std::cos(7 * y);
  };
  cv::Mat truth;
  cv::Mat z = height_from_normals(normals_of(128, surface, &truth));
  ASSERT_EQ(z.size(), truth.size());
  EXPECT_NEAR(cv::mean(z)[0], 0.0, 1e-6);
  const double error = rms(z - truth), amplitude = rms(truth);
  EXPECT_LT(error, 0.05 * amplitude) << "height error " << error << " vs amplitude " << amplitude;
  // The bump is up, in plane units: its top stands ~0.08 above its surroundings.
  EXPECT_GT(z.at<float>(64, 64) - z.at<float>(64, 20), 0.05);
}

TEST(Relief, HeightMatchesTheMirroredDftSolveToFloatRounding) {
  // Even sides take the cosine-transform path, odd ones the mirrored DFT.
  auto expect_same = [](const cv::Mat& normals, const std::string& what) {
    const cv::Mat z = height_from_normals(normals), ref = reference_height_from_normals(normals);
    ASSERT_EQ(z.size(), ref.size()) << what;
    double lo, hi;
    cv::minMaxLoc(ref, &lo, &hi);
    EXPECT_LE(cv::norm(z, ref, cv::NORM_INF), 1e-5 * (hi - lo)) << what << ", range " << hi - lo;
  };
  const int sizes[][2] = {{2, 2},   {7, 5},   {8, 6},    {6, 7},
                          {64, 48}, {48, 64}, {100, 50}, {256, 256}};
  for (const auto& s : sizes)
    expect_same(random_normals(s[0], s[1], unsigned(s[0] * 1000 + s[1])),
                std::to_string(s[0]) + "x" + std::to_string(s[1]));
  auto bumps = [](double x, double y) {
    const double u = x - 0.5;
    return 0.08 * std::exp(-(x * x + y * y) / 0.1) - 0.05 * std::exp(-(u * u + y * y) / 0.02) +
           0.03 * x;
  };
  expect_same(normals_of(128, bumps), "bumps 128");
  expect_same(normals_of(75, bumps), "bumps 75");
  // Wider than tall, from a crop (not continuous).
  expect_same(normals_of(96, bumps)(cv::Rect(0, 16, 96, 64)), "bumps 96x64 crop");
}

TEST(Relief, FlatNormalsAreFlatAndUnoccluded) {
  cv::Mat n(32, 32, CV_32FC3, cv::Scalar(0, 0, 1));
  cv::Mat z = height_from_normals(n);
  double lo, hi;
  cv::minMaxLoc(z, &lo, &hi);
  EXPECT_LT(std::max(std::abs(lo), std::abs(hi)), 1e-6);
  cv::Mat ao = ambient_occlusion(z, 2.0 / 32);
  cv::minMaxLoc(ao, &lo, &hi);
  EXPECT_FLOAT_EQ(float(lo), 1.f);
}

TEST(Relief, APitIsOccludedAndItsRimIsNot) {
  auto pit = [](double x, double y) { return -0.2 * std::exp(-(x * x + y * y) / 0.02); };
  cv::Mat truth;
  normals_of(96, pit, &truth);
  cv::Mat ao = ambient_occlusion(truth, 2.0 / 96);
  const float centre = ao.at<float>(48, 48), far = ao.at<float>(5, 5);
  EXPECT_LT(centre, 0.8f);
  EXPECT_GT(far, 0.98f);
  double lo, hi;
  cv::minMaxLoc(ao, &lo, &hi);
  EXPECT_GE(lo, 0.0);
  EXPECT_LE(hi, 1.0);
}

TEST(Relief, TileableMapsWrapWithoutASeam) {
  // A gradient with noise: nothing about it tiles.
  std::mt19937 rng(3);
  std::normal_distribution<float> noise(0.f, 0.02f);
  cv::Mat m(64, 80, CV_32FC3);
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x)
      m.at<cv::Vec3f>(y, x) = cv::Vec3f(0.2f + 0.6f * x / m.cols + noise(rng),
                                        0.3f + 0.5f * y / m.rows + noise(rng), 0.5f + noise(rng));
  EXPECT_GT(seam_ratio(m), 3.0);
  cv::Mat t = make_tileable(m, false);
  EXPECT_LE(seam_ratio(t), 1.2) << "the issue's criterion";
  // The centre is the original (its blend weight is 0).
  EXPECT_EQ(cv::norm(t.at<cv::Vec3f>(32, 40) - m.at<cv::Vec3f>(32, 40)), 0.0);
  // An edge texel on the centre row is the original at the cut (weight 1 at the edge), so the
  // left and right edges meet as neighbouring columns did.
  const TileCut cut = choose_tile_cut({m});
  EXPECT_GE(cut.x, 20);
  EXPECT_LE(cut.x, 60);
  EXPECT_GE(cut.y, 16);
  EXPECT_LE(cut.y, 48);
  EXPECT_EQ(cv::norm(t.at<cv::Vec3f>(32, 0) - m.at<cv::Vec3f>(32, cut.x)), 0.0);
  EXPECT_EQ(cv::norm(t.at<cv::Vec3f>(32, 79) - m.at<cv::Vec3f>(32, cut.x - 1)), 0.0);

  // Normals stay unit vectors after their blend.
  auto surface = [](double x, double y) { return 0.05 * x * x + 0.1 * std::sin(5 * y); };
  cv::Mat n = normals_of(64, surface), encoded;
  n.convertTo(encoded, CV_32F, 0.5, 0.5);
  cv::Mat tn = make_tileable(encoded, true);
  EXPECT_LE(seam_ratio(tn), 1.2);
  for (int y = 0; y < 64; y += 7)
    for (int x = 0; x < 64; x += 5) {
      cv::Vec3f e = tn.at<cv::Vec3f>(y, x);
      EXPECT_NEAR(cv::norm(cv::Vec3f(e[0] * 2 - 1, e[1] * 2 - 1, e[2] * 2 - 1)), 1.0, 1e-5);
    }
}

TEST(Relief, TheCutAvoidsHarshStepsAndIsSharedByTheMaps) {
  // Noise with hard stripes through the middle, as a capture's flash highlight leaves them: a
  // cut through the centre would make the wrap-around edge a stripe edge.
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> noise(0.4f, 0.6f);
  cv::Mat m(64, 64, CV_32FC1);
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) {
      const bool stripe = (x >= 24 && x < 40 && x % 2 == 0) || (y >= 24 && y < 40 && y % 2 == 0);
      m.at<float>(y, x) = stripe ? 1.0f : noise(rng);
    }
  const TileCut centre{32, 32};
  EXPECT_GT(seam_ratio(make_tileable(m, false, centre)), 1.5) << "the fixed half-size cut";
  const TileCut cut = choose_tile_cut({m});
  EXPECT_TRUE(cut.x < 24 || cut.x > 40) << cut.x;
  EXPECT_TRUE(cut.y < 24 || cut.y > 40) << cut.y;
  EXPECT_LE(seam_ratio(make_tileable(m, false)), 1.2);

  // Planes: every group is cut where the set as a whole changes least. A second, featureless
  // map does not move the cut; both come out cut there.
  const int n = 64 * 64;
  std::vector<float> planes(2 * n);
  std::copy(m.ptr<float>(), m.ptr<float>() + n, planes.begin());
  for (int i = 0; i < n; ++i) planes[n + i] = 0.2f + 0.001f * float(i % 64);  // a gentle ramp
  make_planes_tileable(planes.data(), 64, 64, {{0, 1, false}, {1, 1, false}});
  cv::Mat first(64, 64, CV_32FC1, planes.data()), second(64, 64, CV_32FC1, planes.data() + n);
  cv::Mat ramp(64, 64, CV_32FC1);
  for (int i = 0; i < n; ++i) ramp.ptr<float>()[i] = 0.2f + 0.001f * float(i % 64);
  const TileCut joint = choose_tile_cut({m, ramp});
  EXPECT_EQ(cv::norm(first, make_tileable(m, false, joint), cv::NORM_INF), 0.0);
  EXPECT_EQ(cv::norm(second, make_tileable(ramp, false, joint), cv::NORM_INF), 0.0);
  EXPECT_TRUE(joint.x < 24 || joint.x > 40) << joint.x;
  // A cut outside the map and maps of different sizes are refused.
  EXPECT_EQ(code_of([&] { make_tileable(m, false, TileCut{0, 10}); }), int(ErrorCode::kInvalidArgument));
  EXPECT_EQ(code_of([&] { choose_tile_cut({m, cv::Mat(32, 32, CV_32FC1, 0.f)}); }),
            int(ErrorCode::kInvalidArgument));
}

TEST(Relief, PngsCarryTheHeightRangeAndDecode) {
  auto bump = [](double x, double y) { return 0.1 * std::exp(-(x * x + y * y) / 0.1); };
  cv::Mat n = normals_of(64, bump), rgb8;
  n.convertTo(rgb8, CV_8UC3, 127.5, 127.5);
  cv::cvtColor(rgb8, rgb8, cv::COLOR_RGB2BGR);
  std::vector<uint8_t> normal_png;
  cv::imencode(".png", rgb8, normal_png);

  HeightPng h = height_png(normal_png);
  EXPECT_LT(h.min_plane_units, 0);
  EXPECT_GT(h.max_plane_units, 0.05);
  const std::string bytes(h.png.begin(), h.png.end());
  EXPECT_NE(bytes.find(std::string("tEXtflashmat:height-range\0", 26)), std::string::npos);
  cv::Mat decoded = cv::imdecode(h.png, cv::IMREAD_UNCHANGED);
  ASSERT_EQ(decoded.type(), CV_16UC1);
  double lo, hi;
  cv::minMaxLoc(decoded, &lo, &hi);
  EXPECT_EQ(lo, 0);
  EXPECT_EQ(hi, 65535);
  EXPECT_GT(decoded.at<uint16_t>(32, 32), 60000);  // the top of the bump

  std::vector<uint8_t> ao = ambient_occlusion_png(normal_png);
  cv::Mat a = cv::imdecode(ao, cv::IMREAD_UNCHANGED);
  ASSERT_EQ(a.type(), CV_8UC1);
  EXPECT_GT(a.at<uint8_t>(32, 32), 250);  // a hilltop sees the whole sky
}

TEST(Relief, BadInputIsATypedError) {
  EXPECT_EQ(code_of([] { height_from_normals(cv::Mat(4, 4, CV_8UC3)); }),
            int(ErrorCode::kInvalidArgument));
  EXPECT_EQ(code_of([] { make_tileable(cv::Mat(4, 4, CV_32FC1), false); }),
            int(ErrorCode::kInvalidArgument));
  EXPECT_EQ(code_of([] { ambient_occlusion(cv::Mat(8, 8, CV_32F, 0.f), 0.0); }),
            int(ErrorCode::kInvalidArgument));
  EXPECT_EQ(code_of([] { height_png({1, 2, 3}); }), int(ErrorCode::kCorruptImage));
  EXPECT_EQ(code_of([] { height_png({}); }), int(ErrorCode::kCorruptImage));
}

}  // namespace
}  // namespace flashmat
