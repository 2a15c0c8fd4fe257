#include "index/exact_retrieval.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>

#include "cache/precompute.h"
#include "index/query_mask.h"
#include "renderer/mask.h"
#include "tests/support/test_library.h"
#include "tests/support/test_support.h"

namespace dmask {
namespace {

using testing::TempDir;

class ExactRetrievalTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string library = testing::WriteLibrary(dir_ / "library", testing::TablesAndChair());
    PrecomputeOptions options;
    options.dmask.mask_size = 64;
    auto cache = testing::PrecomputeAndOpen({library}, dir_ / "cache.dmask", options);
    ASSERT_TRUE(cache.ok()) << cache.status();
    cache_ = std::move(cache).value();
    auto gallery = GalleryFromCache(*cache_, 64, 2);
    ASSERT_TRUE(gallery.ok()) << gallery.status();
    gallery_ = std::move(gallery).value();
  }

  // A request for one of the cache's own masks.
  RetrievalRequest Request(const uint8_t* packed) const {
    RetrievalRequest request;
    request.packed_query = packed;
    request.mask_size = cache_->options().mask_size;
    return request;
  }

  TempDir dir_;
  std::unique_ptr<CacheReader> cache_;
  Gallery gallery_;
};

TEST_F(ExactRetrievalTest, AGalleryMaskFindsItselfFirst) {
  const int64_t chair = *cache_->Find("chair/chair.obj");
  const int view = cache_->options().grid.ViewIndex(2, 1);
  RetrievalRequest request = Request(*cache_->Mask(chair, view));
  request.top_k = 3;
  auto result = RetrieveExact(gallery_, request, TemplateMatchOptions(), 2);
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
  RetrievalRequest request = Request(query->data());
  auto result = RetrieveExact(gallery_, request, TemplateMatchOptions(), 2);
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->per_model[0].model_id, "chair/chair.obj");
  // Azimuth 55 lies between the bins at 40 and 80.
  EXPECT_TRUE(result->hits[0].azimuth_bin == 1 || result->hits[0].azimuth_bin == 2)
      << result->hits[0].azimuth_bin;
}

TEST_F(ExactRetrievalTest, CategoryFilterAndUnknownCategories) {
  const int64_t chair = *cache_->Find("chair/chair.obj");
  RetrievalRequest request = Request(*cache_->Mask(chair, 0));
  request.category = "table";
  auto tables = RetrieveExact(gallery_, request, TemplateMatchOptions(), 1);
  ASSERT_TRUE(tables.ok());
  for (const auto& hit : tables->hits) EXPECT_EQ(hit.category, "table");
  request.category = "sofa";
  auto unknown = RetrieveExact(gallery_, request, TemplateMatchOptions(), 1);
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(std::string(unknown.status().message()).find("the gallery has: chair, table"),
            std::string::npos)
      << unknown.status();
  request.category.clear();
  request.top_k = 0;
  EXPECT_FALSE(RetrieveExact(gallery_, request, TemplateMatchOptions(), 1).ok());
}

}  // namespace
}  // namespace dmask

namespace dmask {
namespace {

TEST(RankScoredEntriesTest, PerImageVariantsOfAPix3dInstanceCountAsOneModel) {
  Gallery gallery;
  gallery.models = {{"model/chair/IKEA_MARKUS/model_-0.1_0.2.obj", "chair"},
                    {"model/chair/IKEA_MARKUS/model_0.3_0.1.obj", "chair"},
                    {"model/chair/IKEA_POANG/model.obj", "chair"}};
  gallery.entries = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}};
  const RetrievalResult result = RankScoredEntries(gallery, {{0, 0.9f}, {1, 0.8f}, {2, 0.7f}}, 2);
  ASSERT_EQ(result.hits.size(), 2u);  // hits are views, variants included
  EXPECT_EQ(result.hits[1].model_id, "model/chair/IKEA_MARKUS/model_0.3_0.1.obj");
  ASSERT_EQ(result.per_model.size(), 2u);
  EXPECT_EQ(result.per_model[0].model_id, "model/chair/IKEA_MARKUS/model_-0.1_0.2.obj");
  EXPECT_EQ(result.per_model[0].instance, "model/chair/IKEA_MARKUS");
  EXPECT_EQ(result.per_model[1].instance, "model/chair/IKEA_POANG");
}

TEST(RankScoredEntriesTest, AViewPriorOrdersViewsThatMatchAlikeByHowOftenTheyArePhotographed) {
  Gallery gallery;  // the spec's 9 × 5 bins
  gallery.models = {{"table/a.obj", "table"}, {"table/b.obj", "table"}};
  // Model a's views at azimuth bins 0 (0°) and 4 (160°) match alike (its two
  // ends); model b matches a little worse, at bin 0.
  gallery.entries = {{0, 4, 1}, {0, 0, 1}, {1, 0, 1}};
  const std::vector<ScoredEntry> scored = {{0, 0.90f}, {1, 0.90f}, {2, 0.89f}};
  RetrievalResult plain = RankScoredEntries(gallery, scored, 3);
  EXPECT_EQ(plain.hits[0].azimuth_bin, 4);  // a tie: the lower entry
  std::vector<CameraRow> rows(20);
  for (CameraRow& row : rows) {
    row.category = "table";
    row.elevation_deg = 30;
  }
  const ViewPrior prior = *ViewPrior::Create(rows);  // tables photographed from azimuth 0
  RetrievalResult with_prior = RankScoredEntries(gallery, scored, 3, &prior, 0.01);
  EXPECT_EQ(with_prior.hits[0].model_id, "table/a.obj");
  EXPECT_EQ(with_prior.hits[0].azimuth_bin, 0);
  EXPECT_FLOAT_EQ(with_prior.hits[0].score, 0.90f);       // hits keep their matching score
  EXPECT_EQ(with_prior.hits[1].model_id, "table/b.obj");  // its front outranks a's back
  EXPECT_EQ(with_prior.per_model[0].azimuth_bin, 0);
  // A weight of 0 is the plain order.
  EXPECT_EQ(RankScoredEntries(gallery, scored, 3, &prior, 0).hits[0].azimuth_bin, 4);
}

}  // namespace
}  // namespace dmask
