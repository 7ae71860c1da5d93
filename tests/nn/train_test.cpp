// Training runs: outputs, exact resume, stop requests, refusals, dataset input, the plot.
#include <atomic>
#include <filesystem>
#include <fstream>
#include <sstream>

#include <gtest/gtest.h>
#include <torch/torch.h>
#include <opencv2/imgcodecs.hpp>

#include "flashmat/base/error.h"
#include "flashmat/maps/map_io.h"
#include "flashmat/model/weights.h"
#include "flashmat/train/train.h"

namespace flashmat {
namespace {

namespace fs = std::filesystem;

class TrainTest : public ::testing::Test {
 protected:
  void SetUp() override {
    at::set_num_threads(1);  // bitwise-reproducible resumes
    dir_ = fs::temp_directory_path() /
           ("flashmat_train_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  TrainOptions tiny(const std::string& name, int64_t steps) const {
    TrainOptions o;
    o.network.width = 0.125;
    o.network.depth = 4;
    o.resolution = 32;
    o.batch = 2;
    o.steps = steps;
    o.learning_rate = 1e-3;
    o.eval_every = 2;
    o.eval_samples = 2;
    o.log_every = 1;
    o.output_dir = (dir_ / name).string();
    return o;
  }
  fs::path dir_;
  std::ostringstream log_;
};

TEST_F(TrainTest, WritesCheckpointLogPlotAndWeights) {
  const TrainResult r = train(tiny("run", 4), log_);
  EXPECT_EQ(r.steps, 4);
  EXPECT_FALSE(r.interrupted);
  EXPECT_GT(r.validation_loss, 0.0);
  const fs::path run = dir_ / "run";
  for (const char* f : {"checkpoint.pt", "log.csv", "loss.png", "model.safetensors"}) {
    EXPECT_TRUE(fs::exists(run / f)) << f;
  }
  std::ifstream csv(run / "log.csv");
  std::string header, line;
  std::getline(csv, header);
  EXPECT_EQ(header, "step,train_loss,val_loss,samples_per_second,elapsed_seconds");
  int rows = 0;
  while (std::getline(csv, line)) ++rows;
  EXPECT_EQ(rows, 4);
  ModelInfo info;
  UNet net = load_model((run / "model.safetensors").string(), &info);
  EXPECT_EQ(info.training_steps, 4);
  EXPECT_EQ(info.config.depth, 4);
  EXPECT_NE(info.evaluation.find("validation_rendering_loss"), std::string::npos);
  EXPECT_EQ(info.generator_version, "flashmat-synth/" + std::to_string(kGeneratorVersion));
  EXPECT_EQ(cv::imread((run / "loss.png").string()).cols, 760);
}

TEST_F(TrainTest, RecordsTheGeneratorVersionItTrainedOn) {
  TrainOptions o = tiny("v3", 1);
  o.synth = SynthConfig::for_version(3);
  train(o, log_);
  ModelInfo info;
  load_model((dir_ / "v3" / "model.safetensors").string(), &info);
  EXPECT_EQ(info.generator_version, "flashmat-synth/3");
}

TEST_F(TrainTest, GlossShareChangesTheTrainingBatchesButNotTheValidationSet) {
  // Plastic always takes a finish, so a share of 0 and of 1 draw different photos. A rate this
  // small leaves the weights as they were, so the validation losses show whether the
  // validation set itself moved with the share.
  auto run = [&](const std::string& name, double share) {
    TrainOptions o = tiny(name, 1);
    o.synth.classes = {"plastic"};
    o.learning_rate = 1e-9;
    o.eval_every = 1;
    o.training_gloss_share = share;
    return train(o, log_);
  };
  const TrainResult matte = run("matte", 0), glossy = run("glossy", 1), own = run("own", -1);
  EXPECT_NE(matte.last_train_loss, glossy.last_train_loss);
  EXPECT_NEAR(matte.validation_loss, glossy.validation_loss, 1e-5 * own.validation_loss);
  EXPECT_NEAR(own.validation_loss, glossy.validation_loss, 1e-5 * own.validation_loss);
  ModelInfo info;
  load_model((dir_ / "glossy" / "model.safetensors").string(), &info);
  EXPECT_EQ(info.extra.at("training_gloss_share"), std::to_string(1.0));
  load_model((dir_ / "own" / "model.safetensors").string(), &info);
  EXPECT_EQ(info.extra.count("training_gloss_share"), 0u);
}

TEST_F(TrainTest, ResumeReproducesAnUninterruptedRun) {
  train(tiny("straight", 4), log_);
  train(tiny("split", 2), log_);
  const TrainResult r = train(tiny("split", 4), log_);
  EXPECT_EQ(r.start_step, 2);
  EXPECT_EQ(r.steps, 4);
  TrainOptions straight = tiny("straight", 4), split = tiny("split", 4);
  UNet a = load_model(straight.output_dir + "/model.safetensors");
  UNet b = load_model(split.output_dir + "/model.safetensors");
  auto pa = a->named_parameters(), pb = b->named_parameters();
  for (const auto& item : pa) {
    EXPECT_TRUE(item.value().allclose(pb[item.key()], 0, 1e-6)) << item.key();
  }
  // The log keeps one row per step across the resume.
  std::ifstream csv(split.output_dir + "/log.csv");
  std::string line;
  int rows = -1;
  while (std::getline(csv, line)) ++rows;
  EXPECT_EQ(rows, 4);
}

TEST_F(TrainTest, TimeBudgetEndsTheRunAndStillExports) {
  TrainOptions o = tiny("budget", 1'000'000);
  o.max_minutes = 1e-6;  // reached after the first step
  const TrainResult r = train(o, log_);
  EXPECT_TRUE(r.out_of_time);
  EXPECT_FALSE(r.interrupted);
  EXPECT_EQ(r.steps, 1);
  EXPECT_GT(r.validation_loss, 0.0);  // the last step is evaluated
  ASSERT_FALSE(r.model_path.empty());
  ModelInfo info;
  load_model(r.model_path, &info);
  EXPECT_EQ(info.training_steps, 1);
  // Resuming a spent budget runs no further step, and exports the losses the log holds.
  const TrainResult again = train(o, log_);
  EXPECT_EQ(again.start_step, 1);
  EXPECT_EQ(again.steps, 1);
  EXPECT_TRUE(again.out_of_time);
  EXPECT_NEAR(again.validation_loss, r.validation_loss, 1e-5 * r.validation_loss);  // as logged
  EXPECT_GT(again.last_train_loss, 0.0);
  ModelInfo exported;
  load_model(again.model_path, &exported);
  EXPECT_NE(exported.evaluation.find("\"validation_rendering_loss\":"), std::string::npos);
  EXPECT_EQ(exported.evaluation.find("-1"), std::string::npos) << exported.evaluation;
  o.max_minutes = -1;
  EXPECT_THROW(train(o, log_), Error);
}

TEST_F(TrainTest, FineTuningStartsFromGivenWeightsWithADecayingRate) {
  train(tiny("base", 2), log_);
  const std::string base = (dir_ / "base" / "model.safetensors").string();
  // Zero steps of learning (rate decays from ~0): the export equals the init
  // weights.
  TrainOptions o = tiny("tuned", 1);
  o.init_weights = base;
  o.learning_rate = 1e-9;
  o.final_learning_rate = 0.0;
  o.loss = TrainLoss::kRelit;
  o.normal_weight = 3;
  o.specular_weight = 0.5;
  o.imprint_weight = 1.5;
  o.grain_weight = 0.5;
  const TrainResult r = train(o, log_);
  EXPECT_EQ(r.start_step, 0);
  EXPECT_NE(log_.str().find("starting from " + base), std::string::npos);
  ModelInfo info;
  UNet a = load_model(base), b = load_model(r.model_path, &info);
  auto pa = a->named_parameters(), pb = b->named_parameters();
  for (const auto& item : pa) {
    EXPECT_TRUE(item.value().allclose(pb[item.key()], 1e-3, 1e-5)) << item.key();
  }
  EXPECT_EQ(info.extra["init_weights"], base);
  EXPECT_EQ(info.extra["loss"], "relit");
  EXPECT_EQ(std::stod(info.extra["normal_weight"]), 3.0);
  EXPECT_EQ(std::stod(info.extra["specular_weight"]), 0.5);
  EXPECT_EQ(std::stod(info.extra["imprint_weight"]), 1.5);
  EXPECT_EQ(std::stod(info.extra["grain_weight"]), 0.5);
  EXPECT_EQ(info.extra.count("diffuse_weight"), 0u);  // not set, not recorded
  TrainOptions negative = o;
  negative.imprint_weight = -0.5;
  EXPECT_THROW(train(negative, log_), Error);
  negative.imprint_weight = 0;
  negative.grain_weight = -1;
  EXPECT_THROW(train(negative, log_), Error);
  // The export counts the init's steps too: 2 before, 1 here.
  EXPECT_EQ(info.training_steps, 1);
  EXPECT_EQ(info.steps_before, 2);
  EXPECT_EQ(info.total_steps(), 3);
  // Resumed after its init file is gone, a fine-tune still exports, without the earlier count.
  const std::string gone = (dir_ / "gone.safetensors").string();
  fs::copy_file(base, gone);
  TrainOptions orphan = tiny("orphan", 1);
  orphan.init_weights = gone;
  train(orphan, log_);
  fs::remove(gone);
  orphan.steps = 2;
  const TrainResult resumed = train(orphan, log_);
  EXPECT_EQ(resumed.start_step, 1);
  ModelInfo orphan_info;
  load_model(resumed.model_path, &orphan_info);
  EXPECT_EQ(orphan_info.training_steps, 2);
  EXPECT_EQ(orphan_info.steps_before, 0);
  EXPECT_NE(log_.str().find("warning: cannot read the init weights"), std::string::npos);
  // A real rate moves the weights away from the init.
  TrainOptions moved = tiny("moved", 2);
  moved.init_weights = base;
  moved.final_learning_rate = 1e-5;
  moved.decay_steps = 10;  // longer than the run, as when a time budget ends it
  UNet c = load_model(train(moved, log_).model_path);
  double change = 0;
  for (const auto& item : c->named_parameters()) {
    change += (item.value() - pa[item.key()]).abs().sum().item<double>();
  }
  EXPECT_GT(change, 0.0);
  // Weights for a narrower network are widened; those for another depth or a wider network,
  // a missing file and a rising "decay" are refused.
  TrainOptions wide = tiny("wide", 1);
  wide.network.width = 0.25;
  wide.init_weights = base;
  wide.learning_rate = 1e-9;
  wide.final_learning_rate = 0.0;
  ModelInfo wide_info;
  UNet widened = load_model(train(wide, log_).model_path, &wide_info);
  EXPECT_NE(log_.str().find("widened flashmat-unet width 0.125 depth 4 -> flashmat-unet width "
                            "0.25 depth 4"),
            std::string::npos);
  EXPECT_EQ(widened->config().width, 0.25);
  EXPECT_EQ(wide_info.total_steps(), 3);
  TrainOptions deeper = tiny("deeper", 1);
  deeper.network.depth = 5;
  deeper.init_weights = base;
  EXPECT_THROW(train(deeper, log_), Error);
  TrainOptions narrower = tiny("narrower", 1);
  narrower.network.width = 0.0625;
  narrower.init_weights = base;
  EXPECT_THROW(train(narrower, log_), Error);
  TrainOptions missing = tiny("missing", 1);
  missing.init_weights = (dir_ / "none.safetensors").string();
  EXPECT_THROW(train(missing, log_), Error);
  TrainOptions rising = tiny("rising", 1);
  rising.final_learning_rate = 1.0;
  EXPECT_THROW(train(rising, log_), Error);
}

TEST_F(TrainTest, StopRequestWritesACheckpointAndReturns) {
  std::atomic<bool> stop{true};
  const TrainResult r = train(tiny("stopped", 10), log_, &stop);
  EXPECT_TRUE(r.interrupted);
  EXPECT_EQ(r.steps, 0);
  EXPECT_TRUE(r.model_path.empty());
  EXPECT_TRUE(fs::exists(dir_ / "stopped" / "checkpoint.pt"));
  EXPECT_FALSE(fs::exists(dir_ / "stopped" / "model.safetensors"));
}

TEST_F(TrainTest, RefusesBadOptionsAndForeignCheckpoints) {
  auto expect_invalid = [&](TrainOptions o) {
    try {
      train(o, log_);
      FAIL();
    } catch (const Error& e) {
      EXPECT_EQ(e.code(), ErrorCode::kInvalidArgument) << e.what();
    }
  };
  TrainOptions o = tiny("bad", 1);
  o.resolution = 40;  // not a multiple of 16
  expect_invalid(o);
  o = tiny("bad", 1);
  o.seed = kValidationSeed;
  expect_invalid(o);
  o = tiny("bad", 1);
  o.training_gloss_share = 1.5;
  expect_invalid(o);
  EXPECT_THROW(parse_train_loss("l2"), Error);
  EXPECT_EQ(parse_train_loss("mixed"), TrainLoss::kMixed);
  train(tiny("other", 1), log_);
  o = tiny("other", 2);
  o.network.width = 0.25;  // the checkpoint there is for width 0.125
  expect_invalid(o);
}

TEST_F(TrainTest, TrainsOnADatasetFolder) {
  const fs::path data = dir_ / "dataset";
  fs::create_directories(data);
  for (int i = 0; i < 3; ++i) {
    DatasetSample s;
    s.input = torch::rand({1, 3, 40, 40});
    s.maps = constant_svbrdf(1, 40, 40, 0.3 + 0.1 * i, 0.5, 0.04);
    write_dataset_sample(data / ("s" + std::to_string(i) + ".png"), s);
  }
  auto source = make_dataset_source(data.string(), 32);
  auto gen = make_cpu_generator(1);
  SynthesisBatch b = source->next(4, gen);
  EXPECT_EQ(b.photo.sizes(), (std::vector<int64_t>{4, 3, 32, 32}));
  EXPECT_EQ(b.maps.roughness.sizes(), (std::vector<int64_t>{4, 1, 32, 32}));
  TrainOptions o = tiny("data", 2);
  o.dataset_dir = data.string();
  EXPECT_EQ(train(o, log_).steps, 2);
  EXPECT_THROW(make_dataset_source(data.string(), 64), Error);  // tiles too small
  EXPECT_THROW(make_dataset_source((dir_ / "none").string(), 32), Error);
}

TEST(LossPlot, DrawsBothSeries) {
  const fs::path p =
      fs::temp_directory_path() / ("flashmat_plot_" + std::to_string(::getpid()) + ".png");
  plot_loss_curves(p.string(), {{1, 0.5}, {2, 0.4}, {3, 0.3}}, {{2, 0.45}});
  cv::Mat img = cv::imread(p.string());
  ASSERT_FALSE(img.empty());
  EXPECT_EQ(img.rows, 460);
  plot_loss_curves(p.string(), {}, {});  // empty series still give a valid plot
  EXPECT_FALSE(cv::imread(p.string()).empty());
  fs::remove(p);
}

}  // namespace
}  // namespace flashmat
