// Evaluation: metrics against known answers, baselines, reports, the contact sheet.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <gtest/gtest.h>
#include <torch/torch.h>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>

#include "flashmat/base/error.h"
#include "flashmat/train/eval.h"
#include "flashmat/train/train.h"

namespace flashmat {
namespace {

EvalSet constant_set(double diffuse) {
  EvalSet set;
  set.maps = constant_svbrdf(3, 32, 32, diffuse, 0.5, 0.04);
  set.photos = torch::full({3, 3, 32, 32}, 0.3);
  set.source = "test";
  return set;
}

TEST(Evaluate, ReplayHandsOutPrecomputedMapsInSetOrder) {
  Svbrdf all = constant_svbrdf(3, 8, 8, 0.2, 0.5, 0.04);
  all.diffuse.narrow(0, 1, 1).fill_(0.5);
  all.diffuse.narrow(0, 2, 1).fill_(0.8);
  const MapPredictor replay = replay_method(all);
  EXPECT_NEAR(replay(at::zeros({2, 3, 8, 8})).diffuse.mean().item<double>(), 0.35, 1e-6);
  EXPECT_NEAR(replay(at::zeros({1, 3, 8, 8})).diffuse.mean().item<double>(), 0.8, 1e-6);
  try {
    replay(at::zeros({1, 3, 8, 8}));
    ADD_FAILURE() << "a replay past the set's end must throw";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ErrorCode::kInvalidArgument);
  }
}

TEST(Evaluate, PerfectPredictionScoresZeroAndErrorsAreRmse) {
  const EvalSet set = constant_set(0.4);
  EvalMetrics perfect = evaluate(
      [&](const at::Tensor& p) { return constant_svbrdf(p.size(0), 32, 32, 0.4, 0.5, 0.04); }, set,
      2);
  EXPECT_EQ(perfect.samples, 3);
  EXPECT_NEAR(perfect.diffuse + perfect.normal + perfect.roughness + perfect.specular, 0, 1e-7);
  EXPECT_NEAR(perfect.rendering, 0, 1e-7);
  EvalMetrics off = evaluate(
      [&](const at::Tensor& p) { return constant_svbrdf(p.size(0), 32, 32, 0.5, 0.7, 0.04); }, set,
      2);
  EXPECT_NEAR(off.diffuse, 0.1, 1e-6);
  EXPECT_NEAR(off.roughness, 0.2, 1e-6);
  EXPECT_NEAR(off.specular, 0, 1e-7);
  EXPECT_GT(off.rendering, 0.0);
}

TEST(Evaluate, NaiveBaselineUsesTheInputAsDiffuse) {
  const EvalSet set = constant_set(0.3);  // photos are 0.3 everywhere
  EvalMetrics m = evaluate(naive_baseline(), set);
  EXPECT_NEAR(m.diffuse, 0.0, 1e-6);
  EXPECT_NEAR(m.roughness, 0.0, 1e-6);
  EXPECT_NEAR(m.normal, 0.0, 1e-6);
}

TEST(Evaluate, SlopeGainScalesTheTiltAndLeavesTheOtherMaps) {
  // A normal tilted to slope 0.25 (about 14 degrees) along x.
  const auto tilted = [](const at::Tensor& p) {
    Svbrdf maps = constant_svbrdf(p.size(0), 4, 4, 0.3, 0.5, 0.04);
    const double z = 1.0 / std::sqrt(1.0 + 0.0625);
    maps.normal = torch::tensor({0.25 * z, 0.0, z}, torch::kFloat).view({1, 3, 1, 1}).expand(
        {p.size(0), 3, 4, 4});
    return maps;
  };
  const at::Tensor photos = torch::full({2, 3, 4, 4}, 0.3);
  const Svbrdf twice = slope_gain_method(tilted, 2.0)(photos);
  const at::Tensor n = twice.normal;
  EXPECT_NEAR((n.select(1, 0) / n.select(1, 2)).mean().item<double>(), 0.5, 1e-5);
  EXPECT_NEAR((n.norm(2, 1) - 1).abs().max().item<double>(), 0.0, 1e-5);
  EXPECT_NEAR(n.select(1, 1).abs().max().item<double>(), 0.0, 1e-7);
  EXPECT_TRUE(twice.diffuse.equal(tilted(photos).diffuse));
  EXPECT_THROW(slope_gain_method(tilted, 0.0), Error);
  EXPECT_THROW(slope_gain_method(tilted, kMaxSlopeGain * 2), Error);
}

TEST(Evaluate, ProceduralSetIsFixedBySeedAndBaselinesRun) {
  SynthConfig c;
  c.size = 32;
  EvalSet a = procedural_eval_set(c, 3, 5), b = procedural_eval_set(c, 3, 5);
  EXPECT_EQ(a.size(), 3);
  EXPECT_TRUE(a.photos.equal(b.photos));
  EXPECT_FALSE(a.photos.equal(procedural_eval_set(c, 3, 6).photos));
  Svbrdf mean = training_mean_maps(c, 4, 1);
  EXPECT_EQ(mean.diffuse.sizes(), (std::vector<int64_t>{1, 3, 1, 1}));
  EvalMetrics m = evaluate(constant_maps_baseline(mean), a);
  EXPECT_GT(m.diffuse, 0.0);
  EXPECT_LT(m.diffuse, 1.0);
  UNet net(NetworkConfig{0.125, 2});
  EvalMetrics n = evaluate(network_method(net), a);
  EXPECT_TRUE(std::isfinite(n.rendering));
}

TEST(Evaluate, PerSampleMetricsAverageToTheTotalAndGroupByClass) {
  // Three samples with diffuse errors 0.1, 0.2, 0.3 against a prediction of 0.5.
  EvalSet set = constant_set(0.4);
  set.maps.diffuse[1].fill_(0.3);
  set.maps.diffuse[2].fill_(0.2);
  set.groups = {"wood", "metal", "wood"};
  const MapPredictor predict = [](const at::Tensor& p) {
    return constant_svbrdf(p.size(0), 32, 32, 0.5, 0.5, 0.04);
  };
  std::vector<EvalMetrics> per_sample;
  const EvalMetrics total = evaluate(predict, set, 2, &per_sample);
  ASSERT_EQ(per_sample.size(), 3u);
  EXPECT_NEAR(per_sample[0].diffuse, 0.1, 1e-6);
  EXPECT_NEAR(per_sample[1].diffuse, 0.2, 1e-6);
  EXPECT_NEAR(per_sample[2].diffuse, 0.3, 1e-6);
  EXPECT_EQ(per_sample[2].samples, 1);
  EXPECT_NEAR(total.diffuse, 0.2, 1e-6);
  EXPECT_NEAR(total.rendering,
              (per_sample[0].rendering + per_sample[1].rendering + per_sample[2].rendering) / 3,
              1e-9);

  const auto groups = average_by_group(per_sample, set.groups);
  ASSERT_EQ(groups.size(), 2u);  // sorted by name
  EXPECT_EQ(groups[0].first, "metal");
  EXPECT_EQ(groups[0].second.samples, 1);
  EXPECT_NEAR(groups[0].second.diffuse, 0.2, 1e-6);
  EXPECT_EQ(groups[1].first, "wood");
  EXPECT_EQ(groups[1].second.samples, 2);
  EXPECT_NEAR(groups[1].second.diffuse, 0.2, 1e-6);  // (0.1 + 0.3) / 2
  EXPECT_THROW(average_by_group(per_sample, {"wood"}), Error);
  EXPECT_THROW(average_by_group({}, {}), Error);

  std::vector<EvalMetrics> naive_samples;
  evaluate(naive_baseline(), set, 8, &naive_samples);
  const auto naive_groups = average_by_group(naive_samples, set.groups);
  const std::string md = group_markdown({{"network", groups}, {"naive", naive_groups}});
  EXPECT_NE(md.find("| metal | 1 |"), std::string::npos);
  EXPECT_NE(md.find("| wood | 2 |"), std::string::npos);
  EXPECT_NE(md.find("network / naive"), std::string::npos);
  EXPECT_THROW(group_markdown({{"network", groups}}), Error);
  EXPECT_THROW(group_markdown({{"network", groups}, {"naive", {groups[0]}}}), Error);
}

TEST(Evaluate, ProceduralSetNamesEachSamplesClass) {
  SynthConfig c;
  c.size = 32;
  c.classes = {"metal"};
  const EvalSet set = procedural_eval_set(c, 5, 3);
  EXPECT_EQ(set.groups, std::vector<std::string>(5, "metal"));
}

TEST(Evaluate, OnlyGroupsKeepsTheSamplesOfTheNamedClassesInSetOrder) {
  SynthConfig c;
  c.size = 32;
  c.classes = {"metal", "wood"};
  const EvalSet set = procedural_eval_set(c, 8, 3);
  const EvalSet wood = only_groups(set, {"wood"});
  int64_t w = 0;
  for (size_t i = 0; i < set.groups.size(); ++i) {
    if (set.groups[i] != "wood") continue;
    ASSERT_LT(w, wood.size());
    EXPECT_TRUE(wood.photos[w].equal(set.photos[int64_t(i)]));
    EXPECT_TRUE(wood.maps.roughness[w].equal(set.maps.roughness[int64_t(i)]));
    EXPECT_TRUE(wood.maps.normal[w].equal(set.maps.normal[int64_t(i)]));
    ++w;
  }
  ASSERT_GT(w, 0);
  ASSERT_LT(w, set.size());  // seed 3 draws both classes
  EXPECT_EQ(wood.size(), w);
  EXPECT_EQ(wood.groups, std::vector<std::string>(size_t(w), "wood"));
  EXPECT_NE(wood.source.find("only wood"), std::string::npos);
  EXPECT_EQ(only_groups(set, {"metal", "wood"}).size(), set.size());
  EXPECT_THROW(only_groups(set, {"leather"}), Error);
  EvalSet no_groups = set;
  no_groups.groups.clear();
  EXPECT_THROW(only_groups(no_groups, {"wood"}), Error);
}

TEST(Evaluate, ReportsAndContactSheet) {
  const EvalSet set = constant_set(0.4);
  std::vector<std::pair<std::string, EvalMetrics>> results = {
      {"naive", evaluate(naive_baseline(), set)}};
  auto j = nlohmann::json::parse(metrics_json(results, set.source));
  EXPECT_EQ(j["samples"], 3);
  EXPECT_TRUE(j["methods"]["naive"].contains("rmse_rendering"));
  const std::string md = metrics_markdown(results);
  EXPECT_NE(md.find("| naive |"), std::string::npos);
  const auto path = std::filesystem::temp_directory_path() /
                    ("flashmat_sheet_" + std::to_string(::getpid()) + ".png");
  write_contact_sheet(path.string(), set, {{"naive", naive_baseline()}}, 2, 32);
  cv::Mat sheet = cv::imread(path.string());
  ASSERT_FALSE(sheet.empty());
  EXPECT_EQ(sheet.cols, 32 * (1 + 2 * 6));
  EXPECT_EQ(sheet.rows, 24 + 2 * 32);
  std::filesystem::remove(path);
  EXPECT_THROW(evaluate(naive_baseline(), EvalSet{}), Error);
}

TEST(Evaluate, PhotoFolderGivesASheetWithoutGroundTruth) {
  namespace fs = std::filesystem;
  const fs::path dir =
      fs::temp_directory_path() / ("flashmat_photos_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  EXPECT_THROW(photo_folder_set(dir.string(), {}), Error);  // missing folder
  fs::create_directories(dir);
  EXPECT_THROW(photo_folder_set(dir.string(), {}), Error);  // no photos in it
  // Two real encoded photos of different sizes and formats, and a file that is not a photo.
  cv::Mat a(300, 400, CV_8UC3, cv::Scalar(40, 90, 160)),
      b(128, 128, CV_8UC3, cv::Scalar(200, 200, 200));
  ASSERT_TRUE(cv::imwrite((dir / "b.png").string(), b));
  ASSERT_TRUE(cv::imwrite((dir / "a.jpg").string(), a));
  { std::ofstream((dir / "notes.txt")) << "not a photo"; }
  PhotoOptions options;
  options.output_size = 64;
  const EvalSet set = photo_folder_set(dir.string(), options);
  ASSERT_EQ(set.size(), 2);
  EXPECT_EQ(set.photos.sizes(), (std::vector<int64_t>{2, 3, 64, 64}));
  EXPECT_FALSE(set.maps.normal.defined());
  EXPECT_NE(set.source.find("a.jpg, b.png"), std::string::npos);  // sorted by name
  // OpenCV's BGR order was undone: a.jpg is mostly red (Scalar is B, G, R).
  EXPECT_GT(set.photos[0][0].mean().item<double>(), set.photos[0][2].mean().item<double>());
  const fs::path sheet_path = dir / "sheet.png";
  write_contact_sheet(sheet_path.string(), set, {{"naive", naive_baseline()}}, 2, 32);
  cv::Mat sheet = cv::imread(sheet_path.string());
  ASSERT_FALSE(sheet.empty());
  EXPECT_EQ(sheet.cols, 32 * (1 + 6));  // input + one method, no ground-truth group
  EXPECT_EQ(sheet.rows, 24 + 2 * 32);
  EXPECT_THROW(write_contact_sheet(sheet_path.string(), set, {}, 2, 32), Error);
  // A corrupt photo is refused with the photo module's typed error.
  { std::ofstream((dir / "c.png"), std::ios::binary) << "\x89PNG\r\n\x1a\n garbage"; }
  EXPECT_THROW(photo_folder_set(dir.string(), options), Error);
  fs::remove_all(dir);
}

TEST(EvalSuites, GlossySuiteIsGlossyDielectricsAndReliefSuiteIsStronglyRelieved) {
  SynthConfig c;
  c.size = 32;
  EvalSet glossy = suite_eval_set(EvalSuite::kGlossy, c, 8);
  ASSERT_EQ(glossy.size(), 8);
  EXPECT_NE(glossy.source.find("glossy"), std::string::npos);
  EXPECT_TRUE(glossy.photos.equal(suite_eval_set(EvalSuite::kGlossy, c, 8).photos));
  at::Tensor rough = glossy.maps.roughness.mean({1, 2, 3});
  EXPECT_LT(rough.max().item<double>(), 0.6);
  EXPECT_LT(glossy.maps.specular.mean({1, 2, 3}).max().item<double>(), 0.08);
  for (const auto& g : glossy.groups) EXPECT_NE(g, "metal");

  EvalSet relief = suite_eval_set(EvalSuite::kRelief, c, 6);
  ASSERT_EQ(relief.size(), 6);
  at::Tensor tilt = tilt_degrees(relief.maps.normal);
  at::Tensor med = std::get<0>(tilt.flatten(1).median(1));
  EXPECT_GE(med.min().item<double>(), kStrongReliefDegrees);
  // The test suite is the procedural test set.
  EXPECT_TRUE(suite_eval_set(EvalSuite::kTest, c, 3)
                  .photos.equal(procedural_eval_set(c, 3, kTestSeed).photos));
  EXPECT_EQ(parse_eval_suite("relief"), EvalSuite::kRelief);
  EXPECT_STREQ(eval_suite_name(EvalSuite::kGlossy), "glossy");
  EXPECT_THROW(parse_eval_suite("shiny"), Error);
}

TEST(EvalSuites, GlossChecksSeeAHoleUnderTheHighlightAndAMetallicSpecular) {
  Svbrdf truth = constant_svbrdf(2, 64, 64, 0.1, 0.3, 0.04);
  auto exact = gloss_checks(truth, truth);
  ASSERT_EQ(exact.size(), 2u);
  EXPECT_NEAR(exact[0].mean_specular, 0.04, 1e-6);
  EXPECT_NEAR(exact[0].centre_ratio, 1.0, 1e-5);
  // A hole: the centre of the diffuse at a third, and a bright specular.
  Svbrdf holed = constant_svbrdf(2, 64, 64, 0.1, 0.3, 0.3);
  holed.diffuse.narrow(2, 26, 12).narrow(3, 26, 12).mul_(1.0 / 3.0);
  auto bad = gloss_checks(holed, truth);
  EXPECT_LT(bad[1].centre_ratio, kCentreRatioMin);
  EXPECT_GT(bad[1].mean_specular, kDielectricSpecularMax);
  // A material whose own centre is dark is no hole when the prediction has it too.
  EXPECT_NEAR(gloss_checks(holed, holed)[0].centre_ratio, 1.0, 1e-5);
  const std::string table = gloss_markdown({exact[0], bad[1]}, {"wood", "leather"});
  EXPECT_NE(table.find("| all | 2 | 50 % | 50 % | 50 % | 0 % |"), std::string::npos) << table;
  EXPECT_NE(table.find("| wood | 1 | 100 % | 100 % | 0 % | 0 % |"), std::string::npos) << table;
  // A centre brighter than the truth's (a highlight baked into the diffuse) is the other way out.
  Svbrdf baked = constant_svbrdf(1, 64, 64, 0.1, 0.3, 0.04);
  baked.diffuse.narrow(2, 26, 12).narrow(3, 26, 12).mul_(2.0);
  const std::string both =
      gloss_markdown({bad[1], gloss_checks(baked, truth.slice(0, 1))[0]}, {"a", "a"});
  EXPECT_NE(both.find("| a | 2 | 50 % | 0 % | 50 % | 50 % |"), std::string::npos) << both;
  EXPECT_THROW(gloss_markdown({exact[0]}, {}), Error);
  // A tinted centre: the diffuse under the highlight turned magenta (green down, red and blue
  // up), its luminance nearly kept; a material whose own centre is tinted is no tint when the
  // prediction has it too.
  EXPECT_NEAR(exact[0].centre_tint, 0.0, 1e-6);
  Svbrdf tinted = constant_svbrdf(1, 64, 64, 0.1, 0.3, 0.04);
  at::Tensor centre = tinted.diffuse.narrow(2, 26, 12).narrow(3, 26, 12);
  centre.select(1, 0).mul_(1.3);
  centre.select(1, 1).mul_(0.8);
  centre.select(1, 2).mul_(1.3);
  const GlossCheck t = gloss_checks(tinted, truth.slice(0, 1))[0];
  EXPECT_GT(t.centre_tint, kCentreTintMax);
  EXPECT_GT(t.centre_ratio, kCentreRatioMin);
  EXPECT_LT(t.centre_ratio, kCentreRatioMax);
  EXPECT_NEAR(gloss_checks(tinted, tinted)[0].centre_tint, 0.0, 1e-6);
  char tail[64];
  std::snprintf(tail, sizeof tail, "| 50 %% | %.3f |\n", t.centre_tint);
  const std::string tints = gloss_markdown({exact[0], t}, {"a", "a"});
  EXPECT_NE(tints.find(std::string("| a | 2 | 100 % | 100 % | 0 % | 0 % |")), std::string::npos)
      << tints;
  EXPECT_NE(tints.find(tail), std::string::npos) << tints;
  // Through a method, over a set.
  EvalSet set;
  set.maps = truth;
  set.photos = torch::full({2, 3, 64, 64}, 0.2);
  auto via = gloss_checks([&](const at::Tensor& p) { return holed.slice(0, p.size(0)); }, set, 1);
  ASSERT_EQ(via.size(), 2u);
  EXPECT_LT(via[0].centre_ratio, kCentreRatioMin);
}

TEST(Evaluate, DarknessGroupsSortSamplesByTheirTrueDiffuse) {
  const Svbrdf truth =
      cat({constant_svbrdf(1, 16, 16, 0.01, 0.2, 0.04), constant_svbrdf(1, 16, 16, 0.05, 0.2, 0.04),
           constant_svbrdf(1, 16, 16, 0.4, 0.2, 0.04)});
  const std::vector<std::string> groups = darkness_groups(truth);
  ASSERT_EQ(groups.size(), 3u);
  EXPECT_EQ(groups[0], "near-black (< 0.02)");
  EXPECT_EQ(groups[1], "dark (0.02-0.1)");
  EXPECT_EQ(groups[2], "light (>= 0.1)");
  // They group a gloss table as the classes do.
  const std::vector<GlossCheck> checks = {{0.04, 0.5}, {0.04, 1.0}, {0.04, 1.0}};
  const std::string table = gloss_markdown(checks, groups);
  EXPECT_NE(table.find("| near-black (< 0.02) | 1 | 100 % | 0 % | 100 %"), std::string::npos)
      << table;
  EXPECT_THROW(darkness_groups(Svbrdf{}), Error);
}

TEST(Evaluate, ErrorAttributionReplacesOneMapAtATimeWithTheTruth) {
  EvalSet set;
  set.maps = constant_svbrdf(2, 32, 32, 0.4, 0.5, 0.04);
  set.photos = torch::full({2, 3, 32, 32}, 0.3);
  // Right everywhere but the diffuse, which is half the truth's: a pure level error.
  const MapPredictor half_diffuse = [](const at::Tensor& p) {
    return constant_svbrdf(p.size(0), 32, 32, 0.2, 0.5, 0.04);
  };
  const NamedMetrics rows = error_attribution(half_diffuse, set, 1);
  ASSERT_EQ(rows.size(), 7u);
  EXPECT_EQ(rows[0].first, "method");
  EXPECT_NEAR(rows[0].second.diffuse, 0.2, 1e-6);
  EXPECT_GT(rows[0].second.relit, 0.0);
  for (const auto& [name, m] : rows) {
    SCOPED_TRACE(name);
    const bool fixes_it = name == "true diffuse" || name == "diffuse level corrected" ||
                          name == "all true but the normal";
    if (fixes_it) {
      EXPECT_NEAR(m.rendering, 0.0, 1e-6);
      EXPECT_NEAR(m.relit, 0.0, 1e-6);
    } else {
      EXPECT_NEAR(m.relit, rows[0].second.relit, 1e-6);
    }
    EXPECT_EQ(m.samples, 2);
  }
  EvalSet photos_only = set;
  photos_only.maps = Svbrdf{};
  EXPECT_THROW(error_attribution(half_diffuse, photos_only), Error);
}

TEST(Evaluate, ErrorAttributionAboveTheNetworkSideSaysWhatTheDetailAboveItIsWorth) {
  // A 512 px truth whose diffuse holds a one-pixel checkerboard: detail that no 256 px map
  // can hold, and that bicubic upsampling of one cannot bring back.
  EvalSet set;
  set.maps = constant_svbrdf(1, 512, 512, 0.4, 0.5, 0.04);
  const at::Tensor i = torch::arange(512);
  const at::Tensor checker = ((i.view({512, 1}) + i.view({1, 512})) % 2).to(at::kFloat);
  set.maps.diffuse = (0.4 + 0.1 * (checker * 2 - 1)).expand({1, 3, 512, 512}).contiguous();
  set.photos = torch::full({1, 3, 512, 512}, 0.3);
  const Svbrdf truth = set.maps;
  const MapPredictor exact = [&](const at::Tensor&) { return truth; };
  const NamedMetrics rows = error_attribution(exact, set, 1);
  ASSERT_EQ(rows.size(), 10u);
  EXPECT_NEAR(rows[0].second.diffuse, 0.0, 1e-6);
  EXPECT_EQ(rows[7].first, "its maps at 256 px, bicubic");
  EXPECT_EQ(rows[8].first, "the same with the true detail above 256 px");
  EXPECT_EQ(rows[9].first, "the truth at 256 px, bicubic");
  // Reduced to 256 px the checkerboard averages to its mean: the whole 0.1 is lost, and it
  // shows under the lights too.
  EXPECT_NEAR(rows[9].second.diffuse, 0.1, 1e-3);
  EXPECT_GT(rows[9].second.relit, 0.01);
  EXPECT_NEAR(rows[7].second.diffuse, rows[9].second.diffuse, 1e-6);
  // Adding the truth's detail back to the exact maps' 256 px version gives the truth again.
  EXPECT_NEAR(rows[8].second.diffuse, 0.0, 1e-5);
  EXPECT_NEAR(rows[8].second.relit, 0.0, 1e-5);
}

}  // namespace
}  // namespace flashmat
