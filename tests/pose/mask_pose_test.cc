#include "pose/mask_pose.h"

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "cache/precompute.h"
#include "index/gallery.h"
#include "pose/symmetry.h"
#include "tests/support/test_library.h"
#include "tests/support/test_support.h"

namespace dmask {
namespace {

// A chair with one armrest, so that no two views look alike, and a box.
class MaskPoseTest : public ::testing::Test {
 protected:
  void SetUp() override {
    TriangleMesh armchair = testing::MakeSymmetricChair();
    testing::Append(testing::MakeBox({0.04f, 0.2f, 0.3f}, {0.45f, 0.1f, 0.0f}), &armchair);
    const std::string library = testing::WriteLibrary(
        dir_ / "library", {{"chair/armchair.obj", armchair},
                           {"chair/tall.obj", testing::MakeBox({0.3f, 1.0f, 0.3f})}});
    auto cache = testing::PrecomputeAndOpen({library}, dir_ / "cache.dmask");
    ASSERT_TRUE(cache.ok()) << cache.status();
    cache_ = std::move(cache).value();
    auto gallery = GalleryFromCache(*cache_, 64, 1);
    ASSERT_TRUE(gallery.ok()) << gallery.status();
    gallery_ = std::move(gallery).value();
    auto estimator = MaskPoseEstimator::Create(MaskPoseOptions());
    ASSERT_TRUE(estimator.ok()) << estimator.status();
    estimator_ = std::move(estimator).value();
    auto meshes = meshes_.Get(cache_->model(*cache_->Find("chair/armchair.obj")));
    ASSERT_TRUE(meshes.ok()) << meshes.status();
    armchair_ = *std::move(meshes);
  }

  // The armchair as a photograph shows it: a nearer pinhole camera than the
  // D-masks', off-centre in a larger image.
  cv::Mat PhotographedMask(const ViewAngles& truth) const {
    Intrinsics intrinsics = Intrinsics::FromVerticalFov(45, 320, 240);
    intrinsics.cx += 30;
    auto images = armchair_->caster->Render(
        CameraFrame::Spec(truth.azimuth_deg, truth.elevation_deg, 3.5, truth.inplane_deg),
        intrinsics, false);
    EXPECT_TRUE(images.ok()) << images.status();
    return images->silhouette;
  }

  absl::StatusOr<std::vector<MaskPoseAnswer>> Estimate(const std::vector<MaskPoseQuery>& queries) {
    return estimator_->Estimate(queries, *cache_, [&](const RetrievalRequest& request) {
      return RetrieveExact(gallery_, request, TemplateMatchOptions(), 1);
    });
  }

  // The angle between the directions two views of the cache look from.
  double Separation(int view_a, int view_b) const {
    const GridSpec& grid = cache_->options().grid;
    auto direction = [&](int view) {
      const double azimuth = grid.AzimuthCenter(view / grid.elevation_bins) * M_PI / 180;
      const double elevation = grid.ElevationCenter(view % grid.elevation_bins) * M_PI / 180;
      return Eigen::Vector3d(std::cos(elevation) * std::cos(azimuth),
                             std::cos(elevation) * std::sin(azimuth), std::sin(elevation));
    };
    return std::acos(std::clamp(direction(view_a).dot(direction(view_b)), -1.0, 1.0)) * 180 / M_PI;
  }

  testing::TempDir dir_;
  std::unique_ptr<CacheReader> cache_;
  Gallery gallery_;
  std::unique_ptr<MaskPoseEstimator> estimator_;
  ModelMeshes meshes_;
  std::shared_ptr<const ModelMesh> armchair_;
};

TEST_F(MaskPoseTest, TheGivenModelsBestViewThenRefinementFindTheContinuousPose) {
  const ViewAngles truth{52.5, 27.0, 4.0};  // azimuth bin 1 (40°), elevation bin 1 (30°)
  MaskPoseQuery query;
  query.mask = PhotographedMask(truth);
  query.cad_id = "chair/armchair.obj";
  query.refine = true;
  auto answers = Estimate({query});
  ASSERT_TRUE(answers.ok()) << answers.status();
  const MaskPoseAnswer& answer = answers->front();
  EXPECT_FALSE(answer.cad_retrieved);
  EXPECT_EQ(answer.category, "chair");
  EXPECT_EQ(answer.azimuth_bin, 1);
  EXPECT_EQ(answer.elevation_bin, 1);
  EXPECT_EQ(answer.dmask_view, cache_->options().grid.ViewIndex(1, 1));
  ASSERT_TRUE(answer.refined);
  // Refinement also started from views far from the best one (front and
  // back look alike), and kept the start that explains the mask.
  ASSERT_EQ(answer.starts.size(), static_cast<size_t>(MaskPoseOptions().starts));
  EXPECT_EQ(answer.starts[0], answer.dmask_view);
  for (size_t a = 0; a < answer.starts.size(); ++a) {
    for (size_t b = a + 1; b < answer.starts.size(); ++b) {
      EXPECT_GE(Separation(answer.starts[a], answer.starts[b]),
                MaskPoseOptions().start_separation - 1e-9);
    }
  }
  EXPECT_LT(AzimuthDistance(answer.refined_pose.angles.azimuth_deg, truth.azimuth_deg), 3.0);
  EXPECT_LT(std::abs(answer.refined_pose.angles.elevation_deg - truth.elevation_deg), 3.0);
  EXPECT_LT(std::abs(answer.refined_pose.angles.inplane_deg - truth.inplane_deg), 3.0);
  EXPECT_LT(RotationErrorDegrees(answer.refined_pose.angles, truth), 5.0);
}

TEST_F(MaskPoseTest, StartsAreTheBestViewsSeparatedByTheOption) {
  MaskPoseQuery query;
  query.mask = PhotographedMask({200, 35, 0});
  query.cad_id = "chair/armchair.obj";
  query.refine = true;
  auto starts_with = [&](double separation) {
    MaskPoseOptions options;
    options.start_separation = separation;
    auto estimator = MaskPoseEstimator::Create(options);
    EXPECT_TRUE(estimator.ok()) << estimator.status();
    auto answers = (*estimator)->Estimate({query}, *cache_, [](const RetrievalRequest&) {
      return absl::StatusOr<RetrievalResult>(absl::InternalError("the model is given"));
    });
    EXPECT_TRUE(answers.ok()) << answers.status();
    return answers.ok() ? answers->front().starts : std::vector<int>();
  };
  // No separation: the four best views, whatever side they show.
  const std::vector<int> nearest = starts_with(0);
  ASSERT_EQ(nearest.size(), 4u);
  // The whole sphere apart: the best view alone.
  EXPECT_EQ(starts_with(180), std::vector<int>{nearest[0]});
  // In between, each start is far enough from those before it, and a view
  // is skipped only for being too near one of them.
  const std::vector<int> apart = starts_with(60);
  ASSERT_EQ(apart.size(), 4u);
  EXPECT_EQ(apart[0], nearest[0]);
  for (size_t a = 0; a < apart.size(); ++a) {
    for (size_t b = a + 1; b < apart.size(); ++b) EXPECT_GE(Separation(apart[a], apart[b]), 60);
  }
  EXPECT_FALSE(MaskPoseEstimator::Create([] {
                 MaskPoseOptions options;
                 options.start_separation = 181;
                 return options;
               }())
                   .ok());
}

TEST_F(MaskPoseTest, WithoutAModelRetrievalPicksTheOneWhoseViewsExplainTheMask) {
  MaskPoseQuery query;
  query.mask = PhotographedMask({200.0, 12.0, 0.0});  // azimuth bin 5, elevation bin 0
  query.category = "chair";
  auto answers = Estimate({query});
  ASSERT_TRUE(answers.ok()) << answers.status();
  const MaskPoseAnswer& answer = answers->front();
  EXPECT_EQ(answer.cad_id, "chair/armchair.obj");
  EXPECT_EQ(answer.instance, "chair/armchair.obj");
  EXPECT_TRUE(answer.cad_retrieved);
  EXPECT_GT(answer.score, 0.8f);
  EXPECT_EQ(answer.azimuth_bin, 5);
  EXPECT_EQ(answer.elevation_bin, 0);
  EXPECT_FALSE(answer.refined);
}

TEST_F(MaskPoseTest, RefiningSeveralRetrievedModelsKeepsTheOneThatFitsTheMask) {
  // Retrieval that ranks the wrong model first, as look-alikes do on real
  // masks: the tall box, then the armchair.
  const RetrieveFunction wrong_first = [&](RetrievalRequest request) {
    request.top_k = 2;  // both models, whatever was asked
    absl::StatusOr<RetrievalResult> found =
        RetrieveExact(gallery_, request, TemplateMatchOptions(), 1);
    if (!found.ok()) return found;
    std::stable_sort(found->per_model.begin(), found->per_model.end(),
                     [](const RetrievalHit& a, const RetrievalHit& b) {
                       return a.model_id == "chair/tall.obj" && b.model_id != "chair/tall.obj";
                     });
    found->hits = {found->per_model.front()};
    return found;
  };
  MaskPoseQuery query;
  query.mask = PhotographedMask({52.5, 27.0, 4.0});
  query.category = "chair";
  query.refine = true;
  for (const int candidates : {1, 2}) {
    MaskPoseOptions options;
    options.candidates = candidates;
    auto estimator = MaskPoseEstimator::Create(options);
    ASSERT_TRUE(estimator.ok()) << estimator.status();
    auto answers = (*estimator)->Estimate({query}, *cache_, wrong_first);
    ASSERT_TRUE(answers.ok()) << answers.status();
    const MaskPoseAnswer& answer = answers->front();
    EXPECT_TRUE(answer.cad_retrieved);
    ASSERT_TRUE(answer.refined);
    EXPECT_EQ(answer.cad_id, candidates == 1 ? "chair/tall.obj" : "chair/armchair.obj");
    if (candidates == 1) {
      EXPECT_TRUE(answer.ranked.empty());
    } else {
      EXPECT_GT(answer.refined_pose.iou, 0.9);
      EXPECT_LT(RotationErrorDegrees(answer.refined_pose.angles, {52.5, 27.0, 4.0}), 5.0);
      // The rerank: the answer's model first with its IoU, then retrieval's first.
      ASSERT_EQ(answer.ranked.size(), 2u);
      EXPECT_EQ(answer.ranked[0].cad_id, "chair/armchair.obj");
      EXPECT_EQ(answer.ranked[0].iou, answer.refined_pose.iou);
      EXPECT_EQ(answer.ranked[0].fit, answer.fit);  // no prior: the fit is the IoU
      EXPECT_EQ(answer.fit, answer.refined_pose.iou);
      EXPECT_EQ(answer.ranked[1].cad_id, "chair/tall.obj");
      EXPECT_LT(answer.ranked[1].iou, answer.ranked[0].iou);
    }
  }
}

TEST_F(MaskPoseTest, BadQueriesFailNamingTheQuery) {
  MaskPoseQuery good;
  good.mask = PhotographedMask({52.5, 27.0, 4.0});
  MaskPoseQuery empty;
  empty.mask = cv::Mat1b::zeros(64, 64);
  auto answers = Estimate({good, empty});
  ASSERT_FALSE(answers.ok());
  EXPECT_EQ(answers.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(std::string(answers.status().message()).find("query 1"), std::string::npos)
      << answers.status();

  MaskPoseQuery unknown = good;
  unknown.cad_id = "chair/missing.obj";
  answers = Estimate({unknown});
  ASSERT_FALSE(answers.ok());
  EXPECT_NE(std::string(answers.status().message()).find("chair/missing.obj"), std::string::npos);

  MaskPoseQuery other_category = good;
  other_category.category = "sofa";
  answers = Estimate({other_category});
  ASSERT_FALSE(answers.ok());
  EXPECT_NE(std::string(answers.status().message()).find("sofa"), std::string::npos);
}

// A wardrobe-like box looks the same from the front and the back: on a grid
// with a half turn among its azimuth steps, that turn is a silhouette
// symmetry, and a view prior decides which of the two poses is answered.
TEST(MaskPoseSymmetryTest, AViewPriorChoosesBetweenPosesAMaskCannotTellApart) {
  testing::TempDir dir;
  const std::string library = testing::WriteLibrary(
      dir / "library", {{"wardrobe/box.obj", testing::MakeBox({0.4f, 0.5f, 0.2f})}});
  PrecomputeOptions options;
  options.dmask.grid.azimuth_bins = 12;  // 30° steps: 180° is one
  auto cache = testing::PrecomputeAndOpen({library}, dir / "cache.dmask", options);
  ASSERT_TRUE(cache.ok()) << cache.status();
  const int64_t box = *(*cache)->Find("wardrobe/box.obj");
  const absl::StatusOr<std::vector<double>> symmetries = SilhouetteSymmetries(**cache, box);
  ASSERT_TRUE(symmetries.ok()) << symmetries.status();
  EXPECT_NE(std::find(symmetries->begin(), symmetries->end(), 180.0), symmetries->end());
  EXPECT_EQ(std::find(symmetries->begin(), symmetries->end(), 90.0), symmetries->end());

  ModelMeshes meshes;
  auto mesh = meshes.Get((*cache)->model(box));
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  const ViewAngles truth{40.0, 20.0, 0.0};
  auto images = (*mesh)->caster->Render(
      CameraFrame::Spec(truth.azimuth_deg, truth.elevation_deg, 3.5, truth.inplane_deg),
      Intrinsics::FromVerticalFov(45, 320, 240), false);
  ASSERT_TRUE(images.ok()) << images.status();
  MaskPoseQuery query;
  query.mask = images->silhouette;
  query.cad_id = "wardrobe/box.obj";
  query.refine = true;
  const RetrieveFunction no_retrieval = [](const RetrievalRequest&) {
    return absl::StatusOr<RetrievalResult>(absl::InternalError("not called"));
  };
  for (const double photographed : {40.0, 220.0}) {
    std::vector<CameraRow> rows(10);
    for (CameraRow& row : rows) {
      row.category = "wardrobe";
      row.azimuth_deg = photographed;
      row.elevation_deg = 20;
    }
    auto estimator = MaskPoseEstimator::Create(MaskPoseOptions(), *ViewPrior::Create(rows));
    ASSERT_TRUE(estimator.ok()) << estimator.status();
    auto answers = (*estimator)->Estimate({query}, **cache, no_retrieval);
    ASSERT_TRUE(answers.ok()) << answers.status();
    const MaskPoseAnswer& answer = answers->front();
    ASSERT_TRUE(answer.refined);
    EXPECT_LT(AzimuthDistance(answer.refined_pose.angles.azimuth_deg, photographed), 5.0)
        << "prior at " << photographed << ": " << answer.refined_pose.angles.azimuth_deg;
    EXPECT_GT(answer.refined_pose.iou, 0.9);
    EXPECT_GT(answer.fit, answer.refined_pose.iou);  // the prior favours the answer's view
    // Each start's answer was also scored turned by the symmetries, and the
    // turn fits as well as the refined pose.
    ASSERT_EQ(answer.refined_starts.size(), answer.starts.size());
    for (const RefinedStart& start : answer.refined_starts) {
      ASSERT_EQ(start.turned.size(), symmetries->size());
      const size_t half = static_cast<size_t>(
          std::find(symmetries->begin(), symmetries->end(), 180.0) - symmetries->begin());
      EXPECT_NEAR(start.turned[half].iou, start.refined.iou, 0.02);
      EXPECT_NEAR(
          AzimuthDistance(start.turned[half].angles.azimuth_deg, start.refined.angles.azimuth_deg),
          180.0, 1e-9);
    }
  }
  // Without a prior nothing is turned.
  auto plain = MaskPoseEstimator::Create(MaskPoseOptions());
  auto answers = (*plain)->Estimate({query}, **cache, no_retrieval);
  ASSERT_TRUE(answers.ok()) << answers.status();
  for (const RefinedStart& start : answers->front().refined_starts) {
    EXPECT_TRUE(start.turned.empty());
  }
}

}  // namespace
}  // namespace dmask
