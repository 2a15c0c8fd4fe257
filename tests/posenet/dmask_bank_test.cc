#include "posenet/dmask_bank.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "cache/cache.h"
#include "midlevel/object_crop.h"
#include "tests/posenet/pose_test_data.h"
#include "tests/support/test_support.h"

namespace dmask {
namespace {

using testing::BarWidth;
using testing::CenteredBar;
using testing::kBarsModel;
using testing::TempDir;

double Overlap(const cv::Mat1f& a, const cv::Mat1f& b) {
  return cv::sum(cv::min(a, b))[0] / cv::sum(cv::max(a, b))[0];
}

TEST(DMaskBankTest, PlacesADMaskWhereTheObjectLiesInItsFeatureCrop) {
  // A 30 × 60 object in a 100 × 100 image, cropped as the features are ...
  cv::Mat1f image(100, 100, 0.0f);
  image(cv::Rect(20, 10, 30, 60)).setTo(1.0f);
  ObjectCropOptions crop;
  crop.size = 32;
  auto object = CropPlanes(image, cv::Rect2d(20, 10, 30, 60), crop);
  ASSERT_TRUE(object.ok()) << object.status();
  // ... and its D-mask (the silhouette's box padded to a square, 64 px).
  const cv::Mat1f placed = PlaceDMaskInCrop(CenteredBar(64, 64, 32), 32, crop.margin);
  EXPECT_GT(Overlap(cv::Mat1f(*object), placed), 0.9);
  // Shifted by a few pixels it no longer lines up.
  cv::Mat1f shifted(32, 32, 0.0f);
  placed(cv::Rect(0, 0, 28, 32)).copyTo(shifted(cv::Rect(4, 0, 28, 32)));
  EXPECT_LT(Overlap(cv::Mat1f(*object), shifted), 0.8);
}

TEST(DMaskBankTest, GathersViewsByBinAndNamesMissingModels) {
  TempDir dir;
  ASSERT_TRUE(testing::WriteBarsCache(dir / "bars.dmask").ok());
  auto cache = CacheReader::Open(dir / "bars.dmask");
  ASSERT_TRUE(cache.ok()) << cache.status();
  auto bank =
      DMaskBank::Create(**cache, {kBarsModel, kBarsModel}, 32, ObjectCropOptions().margin, 1);
  ASSERT_TRUE(bank.ok()) << bank.status();
  EXPECT_EQ(bank->model_count(), 1);
  const torch::Tensor masks =
      bank->Gather(torch::tensor({0, 0}, torch::kLong), torch::tensor({0, 8}, torch::kLong),
                   torch::tensor({2, 4}, torch::kLong));
  ASSERT_EQ(masks.sizes(), (std::vector<int64_t>{2, 1, 32, 32}));
  // The wider bar of bin 8 covers more of the frame, in proportion.
  const double narrow = masks[0].sum().item<double>(), wide = masks[1].sum().item<double>();
  EXPECT_NEAR(wide / narrow, BarWidth(8) / static_cast<double>(BarWidth(0)), 0.25);
  auto missing =
      DMaskBank::Create(**cache, {"model/chair/b/model.obj"}, 32, ObjectCropOptions().margin, 1);
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("'model/chair/b/model.obj' is not in cache"),
            std::string::npos);
}

}  // namespace
}  // namespace dmask
