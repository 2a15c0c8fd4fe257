#include "midlevel/proxy_eval.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "midlevel/encoder_training.h"
#include "midlevel/own_encoder.h"
#include "tests/midlevel/midlevel_test_data.h"

namespace dmask {
namespace {

using testing::TempDir;
using testing::TinyDataset;
using testing::TinyTraining;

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
