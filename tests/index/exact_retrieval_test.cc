#include "index/exact_retrieval.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <opencv2/imgproc.hpp>

#include "cache/precompute.h"
#include "index/query_mask.h"
#include "renderer/mask.h"
#include "tests/support/test_support.h"

namespace dmask {
namespace {

using testing::TempDir;

std::vector<uint8_t> Pack(const cv::Mat1b& image) {
  std::vector<uint8_t> packed(PackedMaskBytes(image.rows));
  PackMask(image, packed.data());
  return packed;
}

TEST(TemplateMatcherTest, ScoresAreOneForTheSameMaskAndFallWithDifference) {
  const TemplateMatcher matcher((TemplateMatchOptions()));
  cv::Mat1b disc(128, 128, uint8_t{0});
  cv::circle(disc, cv::Point(64, 64), 60, 255, cv::FILLED);
  cv::Mat1b bar(128, 128, uint8_t{0});
  bar(cv::Rect(0, 44, 128, 40)) = 255;
  const auto disc_packed = Pack(disc), bar_packed = Pack(bar);
  const auto query = matcher.Prepare(disc_packed.data());
  EXPECT_NEAR(matcher.Score(query, disc_packed.data()), 1.0f, 1e-5);
  const float disc_bar = matcher.Score(query, bar_packed.data());
  EXPECT_LT(disc_bar, 0.8f);
  EXPECT_GT(disc_bar, 0.3f);
  // A smaller copy of the disc inside the mask matches well at scale 0.8.
  cv::Mat1b small(128, 128, uint8_t{0});
  cv::circle(small, cv::Point(64, 64), 48, 255, cv::FILLED);
  const auto small_packed = Pack(small);
  EXPECT_GT(matcher.Score(matcher.Prepare(small_packed.data()), disc_packed.data()), 0.95f);
  // Symmetric up to the scale set (0.8 and 1.25 are inverses).
  EXPECT_NEAR(matcher.Score(query, small_packed.data()),
              matcher.Score(matcher.Prepare(small_packed.data()), disc_packed.data()), 0.02f);
  TemplateMatchOptions bad;
  bad.scales = {0.1};
  EXPECT_FALSE(bad.Check().ok());
}

class ExactRetrievalTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string library = dir_ / "library";
    ::mkdir(library.c_str(), 0755);
    ::mkdir((library + "/table").c_str(), 0755);
    ::mkdir((library + "/chair").c_str(), 0755);
    testing::WriteObj(testing::MakeBox({1.0f, 0.1f, 0.6f}), library + "/table/flat.obj");
    testing::WriteObj(testing::MakeBox({0.3f, 1.0f, 0.3f}), library + "/table/tall.obj");
    testing::WriteObj(testing::MakeSymmetricChair(), library + "/chair/chair.obj");
    PrecomputeOptions options;
    options.progress = false;
    options.dmask.mask_size = 64;
    ASSERT_TRUE(Precompute({library}, dir_ / "cache.dmask", options).ok());
    auto cache = CacheReader::Open(dir_ / "cache.dmask");
    ASSERT_TRUE(cache.ok());
    cache_ = std::move(cache).value();
  }

  TempDir dir_;
  std::unique_ptr<CacheReader> cache_;
};

TEST_F(ExactRetrievalTest, AGalleryMaskFindsItselfFirst) {
  const int64_t chair = *cache_->Find("chair/chair.obj");
  const int view = cache_->options().grid.ViewIndex(2, 1);
  RetrievalRequest request;
  request.packed_query = *cache_->Mask(chair, view);
  request.top_k = 3;
  auto result = RetrieveExact(*cache_, request, TemplateMatchOptions(), 2);
  ASSERT_TRUE(result.ok()) << result.status();
  ASSERT_EQ(result->hits.size(), 3u);
  EXPECT_EQ(result->hits[0].model_id, "chair/chair.obj");
  EXPECT_EQ(result->hits[0].azimuth_bin, 2);
  EXPECT_EQ(result->hits[0].elevation_bin, 1);
  EXPECT_NEAR(result->hits[0].score, 1.0f, 1e-5);
  EXPECT_GE(result->hits[0].score, result->hits[1].score);
  ASSERT_EQ(result->per_model.size(), 3u);  // three models, each once
  EXPECT_EQ(result->per_model[0].model_id, "chair/chair.obj");
  EXPECT_NE(result->per_model[1].model_id, result->per_model[2].model_id);
}

TEST_F(ExactRetrievalTest, AnOffGridPhotoSilhouetteFindsItsModel) {
  // An uncropped render at an azimuth between bins, normalized like a query.
  TriangleMesh chair = testing::MakeSymmetricChair();
  ApplyNormalization(ComputeNormalization(chair), &chair);
  auto caster = RayCaster::Create(chair);
  ASSERT_TRUE(caster.ok());
  auto images = (*caster)->Render(CameraFrame::Spec(55, 25, 3.0, 4),
                                  Intrinsics::FromVerticalFov(50, 480, 360), false);
  ASSERT_TRUE(images.ok());
  QueryMaskOptions query_options;
  query_options.mask_size = 64;
  auto query = NormalizeMask(images->silhouette, query_options);
  ASSERT_TRUE(query.ok());
  RetrievalRequest request;
  request.packed_query = query->data();
  auto result = RetrieveExact(*cache_, request, TemplateMatchOptions(), 2);
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->per_model[0].model_id, "chair/chair.obj");
  // Azimuth 55 lies between the bins at 40 and 80.
  EXPECT_TRUE(result->hits[0].azimuth_bin == 1 || result->hits[0].azimuth_bin == 2)
      << result->hits[0].azimuth_bin;
}

TEST_F(ExactRetrievalTest, CategoryFilterAndUnknownCategories) {
  const int64_t chair = *cache_->Find("chair/chair.obj");
  RetrievalRequest request;
  request.packed_query = *cache_->Mask(chair, 0);
  request.category = "table";
  auto tables = RetrieveExact(*cache_, request, TemplateMatchOptions(), 1);
  ASSERT_TRUE(tables.ok());
  for (const auto& hit : tables->hits) EXPECT_EQ(hit.category, "table");
  request.category = "sofa";
  auto unknown = RetrieveExact(*cache_, request, TemplateMatchOptions(), 1);
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(std::string(unknown.status().message()).find("the cache has: chair, table"),
            std::string::npos)
      << unknown.status();
  request.category.clear();
  request.top_k = 0;
  EXPECT_FALSE(RetrieveExact(*cache_, request, TemplateMatchOptions(), 1).ok());
}

}  // namespace
}  // namespace dmask
