#include "dataset/pix3d.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <map>

#include "tests/support/test_support.h"

namespace dmask {
namespace {

using testing::TempDir;

TEST(Pix3dTest, RealMeshRcnnSplitLooksAtTheFrontFromSlightlyAbove) {
  // The spec's sanity check on the Mesh R-CNN S1 test split.
  const std::string path = testing::SharedPix3dFile("pix3d_s1_test.json");
  if (path.empty()) GTEST_SKIP() << testing::kNoSharedPix3d;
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
  // Per category, as `dmask dataset stats` prints them.
  std::map<std::string, int> per_category;
  for (const Pix3dSample& sample : *samples) ++per_category[sample.category];
  EXPECT_EQ(per_category, (std::map<std::string, int>{{"bed", 213},
                                                      {"bookcase", 79},
                                                      {"chair", 1165},
                                                      {"desk", 154},
                                                      {"misc", 20},
                                                      {"sofa", 415},
                                                      {"table", 419},
                                                      {"tool", 11},
                                                      {"wardrobe", 54}}));
  // Annotation 0 worked out by hand: c = −Rᵀ·t = (0.43708, 0.46047, 0.75025);
  // elevation = atan2(0.46047, hypot(0.43708, 0.75025) = 0.86828) = 27.938°,
  // azimuth = atan2(0.43708, −0.75025) = 149.776°.
  const Pix3dSample& first = (*samples)[0];
  EXPECT_NEAR(first.angles.azimuth_deg, 149.776, 1e-3);
  EXPECT_NEAR(first.angles.elevation_deg, 27.938, 1e-3);
  // Annotation 100: c = (1.78654, 1.49994, −4.63115): azimuth = atan2(1.78654,
  // 4.63115) = 21.095°, elevation = atan2(1.49994, 4.96381) = 16.814°.
  EXPECT_NEAR((*samples)[100].angles.azimuth_deg, 21.095, 1e-3);
  EXPECT_NEAR((*samples)[100].angles.elevation_deg, 16.814, 1e-3);
  // The camera and box of annotation 0: K = [3549.57, 1512, 2016] of a 3024×4032
  // image; COCO bbox [231, 446, 2273, 3312] → [231, 446, 2504, 3758].
  EXPECT_TRUE(first.has_camera());
  EXPECT_EQ(first.width, 3024);
  EXPECT_EQ(first.height, 4032);
  EXPECT_NEAR(first.focal_px, 3549.574, 1e-3);
  EXPECT_DOUBLE_EQ(first.cx, 1512);
  EXPECT_DOUBLE_EQ(first.bbox[2], 2504);
  EXPECT_DOUBLE_EQ(first.bbox[3], 3758);
}

TEST(Pix3dTest, LabelsUseThePlainBinAndAcceptTheNeighbourWithinTheOverlap) {
  const GridSpec grid;  // 9 bins of 40°, overlap ±2.5°
  ViewAngles angles;
  angles.azimuth_deg = 21.0;  // border of bins 0 and 1 at 20°
  PoseLabels labels = LabelsFor(angles, grid);
  EXPECT_EQ(labels.azimuth_bin, 1);
  EXPECT_EQ(labels.accepted_azimuth_bins, (std::vector<int>{1, 0}));
  angles.azimuth_deg = 30.0;
  labels = LabelsFor(angles, grid);
  EXPECT_EQ(labels.accepted_azimuth_bins, (std::vector<int>{1}));
  angles.azimuth_deg = 341.0;  // border of bins 8 and 0 at 340°
  angles.elevation_deg = 45.0;
  labels = LabelsFor(angles, grid);
  EXPECT_EQ(labels.azimuth_bin, 0);
  EXPECT_EQ(labels.accepted_azimuth_bins, (std::vector<int>{0, 8}));
  EXPECT_EQ(labels.elevation_bin, 2);
  GridSpec thirteen;
  thirteen.azimuth_bins = 13;
  EXPECT_EQ(LabelsFor(angles, thirteen).azimuth_bin, 12);
}

TEST(Pix3dTest, FiltersKeepCategoriesAndDropFlaggedSamples) {
  std::vector<Pix3dSample> samples(4);
  samples[0].category = "chair";
  samples[1].category = "chair";
  samples[1].truncated = true;
  samples[2].category = "bed";
  samples[2].slightly_occluded = true;
  samples[3].category = "sofa";
  Pix3dFilter filter;
  EXPECT_EQ(FilterSamples(samples, filter).size(), 4u);
  filter.categories = {"chair", "bed"};
  EXPECT_EQ(FilterSamples(samples, filter).size(), 3u);
  filter.drop_truncated = true;
  filter.drop_occluded = true;
  const std::vector<Pix3dSample> kept = FilterSamples(samples, filter);
  ASSERT_EQ(kept.size(), 1u);
  EXPECT_EQ(kept[0].category, "chair");
  EXPECT_FALSE(kept[0].truncated);
}

TEST(Pix3dTest, SplitsByTheImagesNumberOrTheMasksWithoutAnImage) {
  std::vector<Pix3dSample> samples(3);
  samples[0].image = "img/chair/0412.jpg";
  samples[0].mask = "mask/chair/0413.png";  // the image decides
  samples[1].mask = "mask/bed/0007.png";
  samples[2].image = "0010.png";  // no folder
  EXPECT_TRUE(InSplit(samples[0], Pix3dSplit::kEven));
  EXPECT_FALSE(InSplit(samples[0], Pix3dSplit::kOdd));
  EXPECT_TRUE(InSplit(samples[1], Pix3dSplit::kOdd));
  EXPECT_TRUE(InSplit(samples[2], Pix3dSplit::kEven));
  for (const Pix3dSample& sample : samples) EXPECT_TRUE(InSplit(sample, Pix3dSplit::kAll));
  Pix3dFilter filter;
  filter.split = *ParsePix3dSplit("odd");
  const std::vector<Pix3dSample> odd = FilterSamples(samples, filter);
  ASSERT_EQ(odd.size(), 1u);
  EXPECT_EQ(odd[0].mask, "mask/bed/0007.png");
  const absl::StatusOr<Pix3dSplit> bad = ParsePix3dSplit("tuning");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("'tuning'"), std::string::npos);
}

TEST(Pix3dTest, ARootWithAMissingImageIsRefusedByName) {
  TempDir dir;
  testing::WriteFile(dir / "pix3d.json", R"([
    {"img": "img/bed/0001.png", "mask": "mask/bed/0001.png", "model": "model/bed/A/model.obj",
     "category": "bed", "rot_mat": [[1,0,0],[0,1,0],[0,0,1]], "trans_mat": [0,0,2],
     "img_size": [640, 480], "focal_length": 35, "bbox": [10, 20, 300, 400]}])");
  ASSERT_EQ(::system(("mkdir -p " + (dir / "img/bed") + " " + (dir / "mask/bed") + " " +
                      (dir / "model/bed/A"))
                         .c_str()),
            0);
  testing::WriteFile(dir / "mask/bed/0001.png", "x");
  testing::WriteFile(dir / "model/bed/A/model.obj", "x");
  auto dataset = OpenPix3dDataset(dir.path());
  ASSERT_FALSE(dataset.ok());
  EXPECT_NE(dataset.status().message().find("img/bed/0001.png"), std::string::npos)
      << dataset.status();
  testing::WriteFile(dir / "img/bed/0001.png", "x");
  dataset = OpenPix3dDataset(dir.path());
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  const Pix3dSample& sample = dataset->samples.at(0);
  // 35 mm on Blender's 32 mm sensor across the larger side (640 px).
  EXPECT_NEAR(sample.focal_px, 35.0 / 32.0 * 640, 1e-9);
  EXPECT_DOUBLE_EQ(sample.cy, 240);
  EXPECT_DOUBLE_EQ(sample.bbox[3], 400);
}

TEST(Pix3dTest, MissingFilesCanBeCountedSkipsInstead) {
  TempDir dir;
  const std::string pose =
      R"("category": "chair", "rot_mat": [[1,0,0],[0,1,0],[0,0,1]], "trans_mat": [0,0,2])";
  testing::WriteFile(dir / "pix3d.json",
                     "[{\"img\": \"img/chair/0001.png\", \"mask\": \"mask/chair/0001.png\", "
                     "\"model\": \"model/chair/A/model.obj\", " +
                         pose +
                         "}, {\"img\": \"img/chair/0002.png\", \"mask\": "
                         "\"mask/chair/0002.png\", \"model\": \"model/chair/B/model.obj\", " +
                         pose + "}]");
  ASSERT_EQ(::system(("mkdir -p " + (dir / "img/chair") + " " + (dir / "mask/chair") + " " +
                      (dir / "model/chair/A"))
                         .c_str()),
            0);
  for (const char* file : {"img/chair/0001.png", "mask/chair/0001.png", "img/chair/0002.png",
                           "mask/chair/0002.png", "model/chair/A/model.obj"}) {
    testing::WriteFile(dir / file, "x");
  }
  auto dataset = OpenPix3dDataset(dir.path());
  ASSERT_FALSE(dataset.ok());
  EXPECT_NE(dataset.status().message().find("1 file(s)"), std::string::npos) << dataset.status();
  EXPECT_NE(dataset.status().message().find("model/chair/B/model.obj"), std::string::npos);
  Pix3dFilter skip;
  skip.drop_missing_files = true;
  dataset = OpenPix3dDataset(dir.path(), "", skip);
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  ASSERT_EQ(dataset->samples.size(), 1u);
  EXPECT_EQ(dataset->samples[0].model, "model/chair/A/model.obj");
  EXPECT_EQ(dataset->dropped_missing, 1);
  EXPECT_EQ(dataset->first_missing, std::vector<std::string>{"model/chair/B/model.obj"});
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
