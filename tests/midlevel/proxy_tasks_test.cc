#include "midlevel/proxy_tasks.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "midlevel/object_crop.h"
#include "tests/midlevel/midlevel_test_data.h"

namespace dmask {
namespace {

using testing::TempDir;
using testing::TinyDataset;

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

}  // namespace
}  // namespace dmask
