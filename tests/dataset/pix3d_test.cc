#include "dataset/pix3d.h"

#include <gtest/gtest.h>

#include <fstream>

#include "tests/support/test_support.h"

namespace dmask {
namespace {

using testing::TempDir;

TEST(Pix3dTest, RealMeshRcnnSplitLooksAtTheFrontFromSlightlyAbove) {
  // The spec's sanity check on the Mesh R-CNN S1 test split.
  const std::string path = "../shared/pix3d/pix3d_s1_test.json";
  if (!std::ifstream(path)) GTEST_SKIP() << path << " not found";
  auto samples = ReadPix3dAnnotations(path);
  ASSERT_TRUE(samples.ok()) << samples.status();
  ASSERT_EQ(samples->size(), 2530u);
  int in_front = 0, low = 0;
  for (const Pix3dSample& sample : *samples) {
    if (sample.angles.azimuth_deg <= 60 || sample.angles.azimuth_deg >= 300) ++in_front;
    if (sample.angles.elevation_deg >= 0 && sample.angles.elevation_deg <= 40) ++low;
  }
  EXPECT_GT(in_front, 2530 / 2) << in_front;
  EXPECT_GT(low, 2530 / 2) << low;
  EXPECT_EQ((*samples)[0].category, "chair");
  EXPECT_EQ((*samples)[0].mask, "mask/chair/0412.png");
  EXPECT_EQ((*samples)[0].image, "img/chair/0412.jpg");
  EXPECT_EQ((*samples)[0].model, "model/chair/SS_042/model.obj");
}

TEST(Pix3dTest, ReadsThePix3dListFormat) {
  TempDir dir;
  testing::WriteFile(dir / "pix3d.json", R"([
    {"img": "img/bed/0001.png", "mask": "mask/bed/0001.png", "model": "model/bed/A/model.obj",
     "category": "bed", "rot_mat": [[1,0,0],[0,1,0],[0,0,1]], "trans_mat": [0,0,2],
     "truncated": true, "occluded": false, "slightly_occluded": 1}
  ])");
  auto samples = ReadPix3dAnnotations(dir / "pix3d.json");
  ASSERT_TRUE(samples.ok()) << samples.status();
  ASSERT_EQ(samples->size(), 1u);
  const Pix3dSample& sample = (*samples)[0];
  EXPECT_EQ(sample.category, "bed");
  EXPECT_TRUE(sample.truncated);
  EXPECT_FALSE(sample.occluded);
  EXPECT_TRUE(sample.slightly_occluded);
  EXPECT_DOUBLE_EQ(sample.translation.z(), 2.0);
}

TEST(Pix3dTest, ErrorsNameTheFileRecordAndField) {
  TempDir dir;
  testing::WriteFile(dir / "bad.json", R"([{"img": "a", "mask": "b", "model": "c",
    "category": "chair", "rot_mat": [[1,0,0],[0,1,0]], "trans_mat": [0,0,2]}])");
  auto samples = ReadPix3dAnnotations(dir / "bad.json");
  ASSERT_FALSE(samples.ok());
  EXPECT_NE(samples.status().message().find("record 0"), std::string::npos);
  EXPECT_NE(samples.status().message().find("rot_mat"), std::string::npos);

  testing::WriteFile(dir / "missing.json", R"([{"img": "a", "model": "c", "category": "x",
    "rot_mat": [[1,0,0],[0,1,0],[0,0,1]], "trans_mat": [0,0,2]}])");
  samples = ReadPix3dAnnotations(dir / "missing.json");
  ASSERT_FALSE(samples.ok());
  EXPECT_NE(samples.status().message().find("'mask'"), std::string::npos);

  testing::WriteFile(dir / "broken.json", "{not json");
  samples = ReadPix3dAnnotations(dir / "broken.json");
  ASSERT_FALSE(samples.ok());
  EXPECT_NE(samples.status().message().find("broken.json"), std::string::npos);

  testing::WriteFile(dir / "split.json", R"({"images": [], "annotations": [
    {"image_id": 3, "category_id": 1}], "categories": []})");
  samples = ReadPix3dAnnotations(dir / "split.json");
  ASSERT_FALSE(samples.ok());
  EXPECT_NE(samples.status().message().find("annotation 0"), std::string::npos);
}

}  // namespace
}  // namespace dmask
