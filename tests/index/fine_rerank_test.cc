#include "index/fine_rerank.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "cache/model_meshes.h"
#include "cache/precompute.h"
#include "dataset/view_prior.h"
#include "renderer/camera.h"
#include "tests/support/test_library.h"
#include "tests/support/test_support.h"

namespace dmask {
namespace {

// Four boxes of one width and depth, from low to tall: their silhouettes
// differ only in proportions, so the view decides which fits.
class FineRerankTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::vector<testing::LibraryModel> models;
    for (int i = 0; i < 4; ++i) {
      models.push_back({"table/box" + std::to_string(i) + ".obj",
                        testing::MakeBox({1.0f, 0.2f + 0.2f * i, 0.6f})});
    }
    library_ = testing::WriteLibrary(dir_ / "library", models);
    coarse_ = MakeCache({library_}, "coarse.dmask", 9, 5, 64, 2.5);
    near_ = MakeCache({library_}, "fine_near.dmask", 36, 10, 32, 2.5);
    far_ = MakeCache({library_}, "fine_far.dmask", 36, 10, 32, 6);
    auto gallery = GalleryFromCache(*coarse_, 32, 1);
    ASSERT_TRUE(gallery.ok()) << gallery.status();
    gallery_ = std::move(gallery).value();
  }

  std::unique_ptr<CacheReader> MakeCache(const std::vector<std::string>& libraries,
                                         const std::string& name, int azimuth_bins,
                                         int elevation_bins, int mask_size, double distance) {
    PrecomputeOptions options;
    options.dmask.grid.azimuth_bins = azimuth_bins;
    options.dmask.grid.elevation_bins = elevation_bins;
    options.dmask.mask_size = mask_size;
    options.dmask.distance = distance;
    auto cache = testing::PrecomputeAndOpen(libraries, dir_ / name, options);
    EXPECT_TRUE(cache.ok()) << cache.status();
    return std::move(cache).value();
  }

  // Box `i` as a photograph shows it: a pinhole camera at `distance`,
  // `shift` pixels off centre in a 320×240 image.
  cv::Mat1b Photograph(int i, const ViewAngles& view, double distance = 4, double shift = 20) {
    auto mesh = meshes_.Get(coarse_->model(*coarse_->Find(Id(i))));
    EXPECT_TRUE(mesh.ok()) << mesh.status();
    Intrinsics intrinsics = Intrinsics::FromVerticalFov(45, 320, 240);
    intrinsics.cx += shift;
    auto images = (*mesh)->caster->Render(
        CameraFrame::Spec(view.azimuth_deg, view.elevation_deg, distance, view.inplane_deg),
        intrinsics, false);
    EXPECT_TRUE(images.ok()) << images.status();
    return images->silhouette;
  }

  static std::string Id(int i) { return "table/box" + std::to_string(i) + ".obj"; }

  // The index's answer as a test wants it: every box, in the given order.
  RetrievalResult Indexed(const std::vector<int>& order) const {
    RetrievalResult result;
    for (const int i : order) {
      RetrievalHit hit;
      hit.model_id = Id(i);
      hit.instance = Id(i);
      hit.category = "table";
      result.per_model.push_back(hit);
    }
    return result;
  }

  QueryMaskOptions MaskOptions() const {
    QueryMaskOptions options;
    options.mask_size = coarse_->options().mask_size;
    return options;
  }

  // The photograph `image` as the index gets it, of category "table";
  // `packed` holds the normalized mask the request points to.
  RetrievalRequest Request(const cv::Mat1b& image, std::vector<uint8_t>* packed) const {
    auto query = NormalizeMask(image, MaskOptions());
    EXPECT_TRUE(query.ok()) << query.status();
    if (query.ok()) *packed = *std::move(query);
    RetrievalRequest request;
    request.packed_query = packed->data();
    request.mask_size = MaskOptions().mask_size;
    request.category = "table";
    return request;
  }

  // Reranks the photograph `image`, cut as its border cuts it unless `uncut`.
  FineRerankResult Rerank(const FineReranker& reranker, const cv::Mat1b& image,
                          const RetrievalResult& indexed, bool uncut = false,
                          const ViewPrior* prior = nullptr) {
    std::vector<uint8_t> packed;
    RetrievalRequest request = Request(image, &packed);
    auto cut = CutByBorder(image, MaskOptions());
    EXPECT_TRUE(cut.ok()) << cut.status();
    request.view_prior = prior;
    auto result = reranker.Rerank(request, uncut ? MaskCut() : *cut, indexed);
    EXPECT_TRUE(result.ok()) << result.status();
    return std::move(result).value();
  }

  std::unique_ptr<FineReranker> Reranker(const FineRerankOptions& options,
                                         std::vector<std::string> caches = {}) {
    if (caches.empty()) caches = {near_->path(), far_->path()};
    auto reranker = FineReranker::Create(gallery_, caches, options);
    EXPECT_TRUE(reranker.ok()) << reranker.status();
    return std::move(reranker).value();
  }

  testing::TempDir dir_;
  std::string library_;
  std::unique_ptr<CacheReader> coarse_, near_, far_;
  Gallery gallery_;
  ModelMeshes meshes_;
};

// The box's silhouette repeats every half turn: the error up to it.
double AzimuthErrorUpToHalfTurn(double a, double b) {
  const double d = std::fmod(std::abs(a - b), 180.0);
  return std::min(d, 180.0 - d);
}

TEST_F(FineRerankTest, PutsTheModelWhoseFineViewFitsFirstAndNamesThatView) {
  FineRerankOptions options;
  options.candidates = 4;
  const auto reranker = Reranker(options);
  const FineRerankResult result =
      Rerank(*reranker, Photograph(2, {25, 22, 0}), Indexed({0, 1, 3, 2}));
  ASSERT_EQ(result.models.size(), 4u);
  ASSERT_EQ(result.views.size(), 4u);
  EXPECT_EQ(result.models[0].model_id, Id(2));
  EXPECT_GT(result.views[0].iou, 0.9);
  EXPECT_LE(AzimuthErrorUpToHalfTurn(result.views[0].azimuth_deg, 25), 10);
  EXPECT_NEAR(result.views[0].elevation_deg, 22, 10);
  for (size_t i = 1; i < result.views.size(); ++i) {
    EXPECT_GE(result.views[i - 1].fit, result.views[i].fit);
  }
}

TEST_F(FineRerankTest, OnlyTheFirstCandidatesAreReordered) {
  FineRerankOptions options;
  options.candidates = 2;
  const auto reranker = Reranker(options);
  // Box 2 is third in the index's order: out of reach.
  const FineRerankResult result =
      Rerank(*reranker, Photograph(2, {25, 22, 0}), Indexed({0, 1, 2, 3}));
  ASSERT_EQ(result.models.size(), 4u);
  EXPECT_EQ(result.views.size(), 2u);
  EXPECT_EQ(result.models[2].model_id, Id(2));
  EXPECT_EQ(result.models[3].model_id, Id(3));
}

TEST_F(FineRerankTest, RetrieveAsksForEveryCandidateAndReturnsTopK) {
  FineRerankOptions options;
  options.candidates = 4;
  const auto reranker = Reranker(options);
  std::vector<uint8_t> packed;
  RetrievalRequest request = Request(Photograph(2, {25, 22, 0}), &packed);
  request.top_k = 1;
  // The index's order puts box 2 last: only a rerank of all four finds it.
  std::vector<int> asked_for;
  const RetrieveFunction retrieve = [&](const RetrievalRequest& asked) {
    asked_for.push_back(asked.top_k);
    RetrievalResult result = Indexed({0, 1, 3, 2});
    result.per_model.resize(std::min<size_t>(result.per_model.size(), asked.top_k));
    result.hits = result.per_model;
    return absl::StatusOr<RetrievalResult>(result);
  };
  auto result = reranker->Retrieve(request, MaskCut(), retrieve);
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(asked_for, std::vector<int>{4});
  ASSERT_EQ(result->models.size(), 1u);
  ASSERT_EQ(result->views.size(), 1u);
  EXPECT_EQ(result->models[0].model_id, Id(2));
  // The index's own answer comes back as long as the request asked.
  ASSERT_EQ(result->indexed.per_model.size(), 1u);
  EXPECT_EQ(result->indexed.per_model[0].model_id, Id(0));
  EXPECT_EQ(result->indexed.hits.size(), 1u);
  // A request for no model at all is refused, not answered empty.
  request.top_k = 0;
  EXPECT_FALSE(reranker->Rerank(request, MaskCut(), Indexed({0})).ok());
}

TEST_F(FineRerankTest, ComparesACutQueryWithViewsCutTheSameWay) {
  FineRerankOptions options;
  options.candidates = 1;
  // Every view is cut and scored: the first step picks views by the uncut
  // IoU, which for a cut box favours views from above.
  options.refit_views = 360;
  const auto reranker = Reranker(options);
  // The tallest box with its lower half beyond the image's bottom edge.
  const cv::Mat1b whole = Photograph(3, {30, 15, 0});
  const cv::Rect box = cv::boundingRect(whole);
  const cv::Mat1b truncated = whole.rowRange(0, box.y + box.height / 2).clone();
  const FineRerankResult cut = Rerank(*reranker, truncated, Indexed({3}));
  const FineRerankResult uncut = Rerank(*reranker, truncated, Indexed({3}), true);
  // Cut the same way, the box's own view fits; taken whole, no view does.
  EXPECT_GT(cut.views[0].iou, 0.9);
  EXPECT_LE(AzimuthErrorUpToHalfTurn(cut.views[0].azimuth_deg, 30), 15);
  EXPECT_NEAR(cut.views[0].elevation_deg, 15, 10);
  EXPECT_GT(cut.views[0].iou, uncut.views[0].iou + 0.05);
}

TEST_F(FineRerankTest, TurnsTheQueryInTheImagePlane) {
  FineRerankOptions unturned;
  unturned.candidates = 1;
  unturned.turn_steps = 0;
  FineRerankOptions turned = unturned;
  turned.turn_steps = 2;
  // The lowest box: a long, thin silhouette, which a turn moves most.
  const cv::Mat1b image = Photograph(0, {25, 22, 8});
  const FineRerankResult without = Rerank(*Reranker(unturned), image, Indexed({0}));
  const FineRerankResult with = Rerank(*Reranker(turned), image, Indexed({0}));
  EXPECT_GT(with.views[0].iou, without.views[0].iou + 0.02);
}

TEST_F(FineRerankTest, EachDistanceIsTriedAndTheNearestPerspectiveWins) {
  FineRerankOptions options;
  options.candidates = 1;
  // Taken from the far cache's distance and one of its views, centred.
  const cv::Mat1b far_photograph = Photograph(3, {20, 45, 0}, 6, 0);
  const FineRerankResult near_only =
      Rerank(*Reranker(options, {near_->path()}), far_photograph, Indexed({3}));
  const FineRerankResult both = Rerank(*Reranker(options), far_photograph, Indexed({3}));
  EXPECT_EQ(near_only.views[0].distance, 2.5);
  EXPECT_EQ(both.views[0].distance, 6);
  EXPECT_GT(both.views[0].iou, 0.9);
  EXPECT_GT(both.views[0].iou, near_only.views[0].iou + 0.02);
}

TEST_F(FineRerankTest, AViewPriorChoosesBetweenTheEndsOfASymmetricModel) {
  FineRerankOptions options;
  options.candidates = 1;
  const auto reranker = Reranker(options);
  const cv::Mat1b image = Photograph(1, {30, 22, 0});
  for (const double photographed : {30.0, 210.0}) {
    std::vector<CameraRow> rows(20);
    for (size_t r = 0; r < rows.size(); ++r) {
      rows[r].category = "table";
      rows[r].azimuth_deg = photographed - 10 + static_cast<double>(r);  // ±10°
      rows[r].elevation_deg = 20;
    }
    auto prior = ViewPrior::Create(rows);
    ASSERT_TRUE(prior.ok()) << prior.status();
    const FineRerankResult result = Rerank(*reranker, image, Indexed({1}), false, &*prior);
    EXPECT_LE(std::abs(WrapAzimuth(result.views[0].azimuth_deg - photographed + 180) - 180), 10)
        << "prior at " << photographed << ", answered " << result.views[0].azimuth_deg;
    EXPECT_GT(result.views[0].fit, result.views[0].iou);
  }
}

TEST_F(FineRerankTest, RefusesFineCachesThatDoNotFitTheIndex) {
  // A fine cache of three boxes only: the index's fourth is missing.
  std::vector<testing::LibraryModel> models;
  for (int i = 0; i < 3; ++i) {
    models.push_back({"table/box" + std::to_string(i) + ".obj",
                      testing::MakeBox({1.0f, 0.2f + 0.2f * i, 0.6f})});
  }
  const std::string partial = testing::WriteLibrary(dir_ / "partial", models);
  const auto lacking = MakeCache({partial}, "partial.dmask", 36, 10, 32, 2.5);
  auto refused = FineReranker::Create(gallery_, {lacking->path()}, FineRerankOptions());
  ASSERT_FALSE(refused.ok());
  EXPECT_EQ(refused.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_NE(refused.status().message().find("box3"), std::string::npos) << refused.status();

  const auto other_grid = MakeCache({library_}, "other.dmask", 24, 10, 32, 6);
  refused =
      FineReranker::Create(gallery_, {near_->path(), other_grid->path()}, FineRerankOptions());
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(refused.status().message().find("other.dmask"), std::string::npos) << refused.status();

  EXPECT_FALSE(
      FineReranker::Create(gallery_, std::vector<std::string>(), FineRerankOptions()).ok());
  std::vector<FineRerankOptions> bad(5);
  bad[0].candidates = 0;
  bad[1].refit_views = 0;
  bad[2].turn_step = 0;
  bad[3].turn_steps = 12;
  bad[4].prior_weight = -1;
  for (const FineRerankOptions& options : bad) {
    EXPECT_FALSE(options.Check().ok());
    EXPECT_FALSE(FineReranker::Create(gallery_, {near_->path()}, options).ok());
  }
}

}  // namespace
}  // namespace dmask
