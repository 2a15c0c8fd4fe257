#include "midlevel/object_crop.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

namespace dmask {
namespace {

TEST(ObjectCropTest, SquareAroundTheBoxInRgbMinusOneToOne) {
  // A red 40×20 block on blue, at (30, 50).
  cv::Mat3b image(120, 160, cv::Vec3b(255, 0, 0));
  cv::rectangle(image, cv::Rect(30, 50, 40, 20), cv::Scalar(0, 0, 255), cv::FILLED);
  ObjectCropOptions options;
  options.size = 64;
  options.margin = 1.0;
  auto crop = CropObject(image, cv::Rect2d(30, 50, 40, 20), options);
  ASSERT_TRUE(crop.ok()) << crop.status();
  ASSERT_EQ(crop->rows, 64);
  // The block fills the middle half of the rows, all the columns: red.
  const cv::Vec3f centre = (*crop)(32, 32);
  EXPECT_NEAR(centre[0], 1.0f, 1e-5);   // R
  EXPECT_NEAR(centre[2], -1.0f, 1e-5);  // B
  const cv::Vec3f above = (*crop)(4, 32);
  EXPECT_NEAR(above[2], 1.0f, 1e-5);           // blue background
  EXPECT_NEAR((*crop)(20, 1)[0], 1.0f, 1e-5);  // the block reaches the left edge
  // A box at the image corner: the square leaves the image; the border is
  // replicated, every value stays in [−1, 1].
  auto corner = CropObject(image, cv::Rect2d(0, 0, 30, 30), ObjectCropOptions());
  ASSERT_TRUE(corner.ok());
  double low, high;
  cv::minMaxLoc(corner->reshape(1), &low, &high);
  EXPECT_GE(low, -1.0);
  EXPECT_LE(high, 1.0);
  EXPECT_FALSE(CropObject(image, cv::Rect2d(500, 500, 10, 10), options).ok());
  EXPECT_FALSE(CropObject(image, cv::Rect2d(10, 10, 0, 10), options).ok());
  options.margin = 0.5;
  EXPECT_FALSE(CropObject(image, cv::Rect2d(10, 10, 5, 5), options).ok());
}

// A crop that shrinks its square more than twice blurs first; the blur must
// not reach the caller's pixels, which a second crop of the same image (the
// pose estimator crops a query's mask at two sides) would then read.
TEST(ObjectCropTest, ShrinkingCropsLeaveTheirInputAsItWas) {
  cv::Mat1f mask(240, 240, 0.0f);
  cv::rectangle(mask, cv::Rect(60, 40, 100, 160), cv::Scalar(1.0), cv::FILLED);
  const cv::Mat1f original = mask.clone();
  ObjectCropOptions options;
  options.size = 16;
  auto first = CropPlanes(mask, cv::Rect2d(60, 40, 100, 160), options);
  ASSERT_TRUE(first.ok()) << first.status();
  EXPECT_EQ(cv::norm(mask, original, cv::NORM_INF), 0.0);
  auto second = CropPlanes(mask, cv::Rect2d(60, 40, 100, 160), options);
  ASSERT_TRUE(second.ok());
  EXPECT_EQ(cv::norm(*first, *second, cv::NORM_INF), 0.0);
  cv::Mat3b image(240, 240, cv::Vec3b(10, 200, 30));
  cv::rectangle(image, cv::Rect(60, 40, 100, 160), cv::Scalar(250, 0, 0), cv::FILLED);
  const cv::Mat3b image_before = image.clone();
  ASSERT_TRUE(CropObject(image, cv::Rect2d(60, 40, 100, 160), options).ok());
  EXPECT_EQ(cv::norm(image, image_before, cv::NORM_INF), 0.0);
}

}  // namespace
}  // namespace dmask
