#include "midlevel/own_encoder.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgproc.hpp>

#include "midlevel/feature_extractor.h"
#include "midlevel/proxy_eval.h"
#include "midlevel/proxy_tasks.h"
#include "synth/synth.h"
#include "tests/support/test_support.h"
#include "util/file.h"

namespace dmask {
namespace {

using testing::TempDir;

std::string TinyDataset(const TempDir& dir) {
  EXPECT_TRUE(MakeDirectories(dir / "library/chair").ok());
  EXPECT_TRUE(MakeDirectories(dir / "library/table").ok());
  testing::WriteObj(testing::MakeSymmetricChair(), dir / "library/chair/a.obj");
  testing::WriteObj(testing::MakeBox({0.8f, 0.4f, 0.5f}), dir / "library/table/b.obj");
  SynthOptions synth;
  synth.libraries = {dir / "library"};
  synth.out = dir / "data";
  synth.images = 24;
  synth.image_size = 64;
  synth.supersampling = 1;
  synth.progress = false;
  EXPECT_TRUE(RunSynth(synth).ok());
  return synth.out;
}

MidlevelTrainingOptions TinyTraining(const std::string& dataset, const std::string& out) {
  MidlevelTrainingOptions options;
  options.encoder.task = "normal";
  options.encoder.input_size = 32;
  options.encoder.width = 4;
  options.dataset = dataset;
  options.out = out;
  options.epochs = 3;
  options.batch = 4;
  options.validation = 0.25;
  options.threads = 1;
  options.progress = false;
  options.seed = testing::TrainingSeed();
  return options;
}

TEST(OwnEncoderTest, TrainingIsDeterministicForASeedAndTheEncoderLoads) {
  TempDir dir;
  const std::string dataset = TinyDataset(dir);
  auto first = TrainMidlevelEncoder(TinyTraining(dataset, dir / "a.pt"));
  ASSERT_TRUE(first.ok()) << first.status();
  auto second = TrainMidlevelEncoder(TinyTraining(dataset, dir / "b.pt"));
  ASSERT_TRUE(second.ok()) << second.status();
  ASSERT_EQ(first->train_loss.size(), 3u);
  EXPECT_EQ(first->train_loss, second->train_loss);
  EXPECT_EQ(first->validation_loss, second->validation_loss);
  EXPECT_GT(first->validation_images, 0);
  testing::RecordFigure("last_over_first_train_loss",
                        first->train_loss.back() / first->train_loss.front());
  EXPECT_LT(first->train_loss.back(), first->train_loss.front());  // it learns something
  // The saved encoder is a feature extractor like any other.
  auto extractor = FeatureExtractor::Create({"normal", dir / "a.pt", 32});
  ASSERT_TRUE(extractor.ok()) << extractor.status();
  auto features = (*extractor)->Extract(torch::zeros({2, 3, 32, 32}));
  ASSERT_TRUE(features.ok()) << features.status();
  EXPECT_EQ(features->sizes(), (std::vector<int64_t>{2, 8, 16, 16}));
  auto other = FeatureExtractor::Create({"normal", dir / "b.pt", 32});
  ASSERT_TRUE(other.ok());
  torch::manual_seed(5);
  const torch::Tensor crops = torch::rand({1, 3, 32, 32});
  EXPECT_TRUE(torch::equal(*(*extractor)->Extract(crops), *(*other)->Extract(crops)));
  // Without a size, an own encoder takes the one it was trained at.
  auto own_size = FeatureExtractor::Create({"normal", dir / "a.pt"});
  ASSERT_TRUE(own_size.ok()) << own_size.status();
  EXPECT_EQ((*own_size)->spec().input_size, 32);
  // The wrong crop size is refused by name.
  auto wrong = FeatureExtractor::Create({"normal", dir / "a.pt", 64});
  ASSERT_FALSE(wrong.ok());
  EXPECT_NE(wrong.status().message().find("takes 32×32 crops"), std::string::npos);
}

TEST(OwnEncoderTest, BadTrainingInputsGiveClearErrors) {
  TempDir dir;
  MidlevelTrainingOptions options = TinyTraining(dir / "nowhere", dir / "x.pt");
  EXPECT_FALSE(TrainMidlevelEncoder(options).ok());
  options.encoder.task = "curvature";
  auto bad_task = TrainMidlevelEncoder(options);
  ASSERT_FALSE(bad_task.ok());
  EXPECT_NE(bad_task.status().message().find("unknown 'curvature'; dmask trains normal, reshading"),
            std::string::npos);
  options.encoder.task = "normal";
  options.encoder.input_size = 48;
  EXPECT_FALSE(TrainMidlevelEncoder(options).ok());
}

TEST(ProxyTaskTest, TargetsOfEveryTask) {
  TempDir dir;
  auto dataset = OpenPix3dDataset(TinyDataset(dir));
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  ObjectCropOptions crop;
  crop.size = 48;
  for (const Pix3dSample& sample : dataset->samples) {
    auto input = CropSampleImage(*dataset, sample, sample.image, crop);
    auto mask = CropSampleMask(*dataset, sample, crop);
    ASSERT_TRUE(input.ok() && mask.ok());
    const cv::Mat1b object = *mask > 0.5f;
    for (const std::string& task : ProxyTasks()) {
      auto target = CropProxyTarget(*dataset, sample, task, crop);
      ASSERT_TRUE(target.ok()) << task << ": " << target.status();
      EXPECT_EQ(target->size(), cv::Size(48, 48));
      EXPECT_EQ(target->channels(), *ProxyTaskChannels(task)) << task;
      double low = 0, high = 0;
      cv::minMaxLoc(target->reshape(1), &low, &high);
      EXPECT_GE(low, -1.0 - 1e-5) << task;
      EXPECT_LE(high, 1.0 + 1e-5) << task;
      if (task == "autoencoding") {
        EXPECT_EQ(cv::norm(*target, *input, cv::NORM_INF), 0.0);
      } else if (task == "depth" && cv::countNonZero(object) > 20) {
        // Relative to the object's median (at full resolution): around 0 on
        // the object once resampled.
        std::vector<float> values;
        for (int r = 0; r < 48; ++r) {
          for (int c = 0; c < 48; ++c) {
            if (object(r, c)) values.push_back(target->at<float>(r, c));
          }
        }
        std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
        EXPECT_LT(std::abs(values[values.size() / 2]), 0.2) << sample.image;
      } else if (task == "edges" && cv::countNonZero(object) > 20) {
        // Edges lie on the silhouette (the object against the room), not in
        // the object's interior.
        cv::Mat1b boundary;
        cv::morphologyEx(object, boundary, cv::MORPH_GRADIENT,
                         cv::getStructuringElement(cv::MORPH_RECT, {3, 3}));
        const cv::Mat1b edge = *target > 0.0f;
        EXPECT_GT(cv::countNonZero(edge & boundary), cv::countNonZero(boundary) / 3)
            << sample.image;
      }
    }
  }
  // The split files carry the targets too.
  auto split = OpenPix3dDataset(dataset->root, dataset->root + "/splits/pix3d_s1_train.json");
  ASSERT_TRUE(split.ok()) << split.status();
  for (const std::string& task : ProxyTasks()) {
    EXPECT_TRUE(CropProxyTarget(*split, split->samples.front(), task, crop).ok()) << task;
  }
  Pix3dSample bare = dataset->samples.front();
  bare.extra.erase("depth");
  auto missing = CropProxyTarget(*dataset, bare, "edges", crop);
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("has no 'depth' target"), std::string::npos);
}

TEST(ProxyEvalTest, AngularErrorsOfKnownRotations) {
  // Half the pixels off by 10°, half by 40°; the weight leaves out a column,
  // and a target that is no unit normal is not scored.
  cv::Mat3f truth(4, 5, cv::Vec3f(0, 0, 1)), predicted(4, 5);
  const auto tilted = [](double degrees) {
    const double a = degrees * M_PI / 180;
    return cv::Vec3f(static_cast<float>(std::sin(a)), 0, static_cast<float>(2 * std::cos(a)));
  };
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 5; ++c) predicted(r, c) = r < 2 ? tilted(10) : tilted(40);
  for (int r = 0; r < 4; ++r) predicted(r, 4) = tilted(40) * 0.5f;  // length does not matter...
  cv::Mat1f weight(4, 5, 1.0f);
  for (int r = 0; r < 4; ++r) weight(r, 4) = 0;  // ...and this column is not counted anyway
  truth(3, 3) = cv::Vec3f(-1, -1, -1);           // nothing hit there
  AngularErrorAccumulator accumulator;
  accumulator.Add(predicted, truth, weight);
  const AngularErrorStats stats = accumulator.Stats();
  EXPECT_EQ(stats.pixels, 15);
  // tilted(a) has the direction (sin a, 0, 2 cos a): its angle to z is atan(tan(a) / 2).
  const double small = std::atan(std::tan(10 * M_PI / 180) / 2) * 180 / M_PI;
  const double large = std::atan(std::tan(40 * M_PI / 180) / 2) * 180 / M_PI;
  EXPECT_NEAR(stats.mean, (8 * small + 7 * large) / 15, 1e-3);
  EXPECT_NEAR(stats.median, small, 0.01);
  EXPECT_NEAR(stats.under_11_25, 8.0 / 15, 1e-9);
  EXPECT_NEAR(stats.under_30, 1.0, 1e-9);
}

TEST(ProxyEvalTest, TrainedEncoderIsMeasuredOnItsTask) {
  TempDir dir;
  const std::string dataset = TinyDataset(dir);
  for (const std::string task : {"normal", "depth"}) {
    MidlevelTrainingOptions training = TinyTraining(dataset, dir / (task + ".pt"));
    training.encoder.task = task;
    training.epochs = 1;
    ASSERT_TRUE(TrainMidlevelEncoder(training).ok()) << task;
    ProxyEvalOptions options;
    options.encoder = training.out;
    options.dataset = dataset;
    options.eval_size = 40;
    options.limit = 10;
    options.pictures = 3;
    options.threads = 1;
    options.progress = false;
    auto report = EvaluateProxyTask(options);
    ASSERT_TRUE(report.ok()) << report.status();
    EXPECT_EQ(report->task, task);
    EXPECT_EQ(report->images, 10);
    EXPECT_GT(report->l1_all, 0);
    EXPECT_LT(report->l1_all, 2);
    EXPECT_GT(report->l1_object, 0);
    EXPECT_EQ(report->angular_object.has_value(), task == "normal");
    if (task == "normal") {
      EXPECT_GT(report->angular_object->pixels, 0);
      EXPECT_GT(report->angular_object->mean, 0);
      EXPECT_LE(report->angular_object->mean, 180);
    }
    EXPECT_EQ(report->sheet.cols, 3 * 40);
    EXPECT_EQ(report->sheet.rows, 22 + 3 * 40);
    auto curves = PlotTrainingCurves(training.out);
    ASSERT_TRUE(curves.ok()) << curves.status();
    EXPECT_FALSE(curves->empty());
  }
  // The decoder is needed to measure the task; without it the error names it.
  ASSERT_EQ(std::remove((dir / "depth.pt.decoder").c_str()), 0);
  ProxyEvalOptions options;
  options.encoder = dir / "depth.pt";
  options.dataset = dataset;
  options.progress = false;
  auto missing = EvaluateProxyTask(options);
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("depth.pt.decoder is missing"), std::string::npos);
}

}  // namespace
}  // namespace dmask
