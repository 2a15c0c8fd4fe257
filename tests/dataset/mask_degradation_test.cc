#include "dataset/mask_degradation.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

namespace dmask {
namespace {

// A block with a thin (3 px) leg below it.
cv::Mat1b BlockWithLeg() {
  cv::Mat1b mask(128, 128, uint8_t{0});
  cv::rectangle(mask, cv::Rect(14, 10, 100, 60), cv::Scalar(255), cv::FILLED);
  cv::rectangle(mask, cv::Rect(40, 70, 3, 50), cv::Scalar(255), cv::FILLED);
  return mask;
}

double IoU(const cv::Mat1b& a, const cv::Mat1b& b) {
  return static_cast<double>(cv::countNonZero(a & b)) / cv::countNonZero(a | b);
}

TEST(MaskDegradationTest, DeterministicForASeedAndWorseByLevel) {
  const cv::Mat1b mask = BlockWithLeg();
  double previous_iou = 1.0;
  for (const MaskDegradation& level : PredictedMaskLevels()) {
    std::mt19937 first(7), second(7);
    const cv::Mat1b a = DegradeMask(mask, level, &first);
    const cv::Mat1b b = DegradeMask(mask, level, &second);
    EXPECT_EQ(cv::countNonZero(a != b), 0) << level.name;
    // Averaged over seeds, heavier levels move further from the truth.
    double iou = 0;
    for (int seed = 0; seed < 20; ++seed) {
      std::mt19937 random(seed);
      iou += IoU(mask, DegradeMask(mask, level, &random)) / 20;
    }
    EXPECT_LT(iou, previous_iou) << level.name;
    EXPECT_GT(iou, 0.6) << level.name;
    previous_iou = iou;
  }
}

TEST(MaskDegradationTest, HeavyLosesThinPartsAndUnknownLevelsAreNamed) {
  auto heavy = PredictedMaskLevel("heavy");
  ASSERT_TRUE(heavy.ok());
  heavy->noise_px = 0;
  heavy->morph_px = 0;
  heavy->max_holes = 0;
  std::mt19937 random(1);
  const cv::Mat1b degraded = DegradeMask(BlockWithLeg(), *heavy, &random);
  EXPECT_EQ(cv::countNonZero(degraded(cv::Rect(38, 80, 8, 35))), 0);  // the leg is gone
  EXPECT_GT(cv::countNonZero(degraded(cv::Rect(14, 10, 100, 60))), 5400);
  auto unknown = PredictedMaskLevel("extreme");
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.status().message().find("light, medium, heavy"), std::string::npos);
}

}  // namespace
}  // namespace dmask
