#include "pose/refine.h"

#include <gtest/gtest.h>

#include <cmath>

#include "cache/model_meshes.h"
#include "index/query_mask.h"
#include "renderer/library.h"
#include "tests/support/test_support.h"

namespace dmask {
namespace {

// A chair with one armrest, so that no two views look alike.
TriangleMesh MakeArmchair() {
  TriangleMesh mesh = testing::MakeSymmetricChair();
  testing::Append(testing::MakeBox({0.04f, 0.2f, 0.3f}, {0.45f, 0.1f, 0.0f}), &mesh);
  return mesh;
}

struct Fixture {
  testing::TempDir dir;
  std::string path = dir / "armchair.obj";
  CachedModel record;

  Fixture() {
    testing::WriteObj(MakeArmchair(), path);
    auto library = Library::Open(path, LibraryOptions());
    EXPECT_TRUE(library.ok()) << library.status();
    record.id = (*library)->models()[0].id;
    record.source_path = path;
    record.source_hash = *(*library)->SourceHash((*library)->models()[0]);
  }
};

// The object's silhouette as a photograph shows it: a pinhole camera at
// `distance` (not the D-masks' 2.5), the object `shift` pixels right of the
// centre of a 320×240 image with a vertical field of view of `fov` degrees.
cv::Mat1b Photograph(const ModelMesh& model, const ViewAngles& truth, double distance = 3.5,
                     double shift = 30, double fov = 45) {
  const CameraFrame camera =
      CameraFrame::Spec(truth.azimuth_deg, truth.elevation_deg, distance, truth.inplane_deg);
  Intrinsics intrinsics = Intrinsics::FromVerticalFov(fov, 320, 240);
  intrinsics.cx += shift;
  const auto images = model.caster->Render(camera, intrinsics, false);
  EXPECT_TRUE(images.ok()) << images.status();
  return images->silhouette;
}

std::vector<uint8_t> Normalized(const cv::Mat1b& image, int mask_size) {
  QueryMaskOptions options;
  options.mask_size = mask_size;
  auto mask = NormalizeMask(image, options);
  EXPECT_TRUE(mask.ok()) << mask.status();
  return *mask;
}

std::vector<uint8_t> PhotographedMask(const ModelMesh& model, const ViewAngles& truth,
                                      int mask_size) {
  return Normalized(Photograph(model, truth), mask_size);
}

class PoseRefinerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto loaded = meshes_.Get(fixture_.record);
    ASSERT_TRUE(loaded.ok()) << loaded.status();
    model_ = *std::move(loaded);
  }

  Fixture fixture_;
  ModelMeshes meshes_;
  std::shared_ptr<const ModelMesh> model_;
  const RefineOptions options_{};
};

TEST_F(PoseRefinerTest, FindsTheViewInsideAndBeyondTheStartingBin) {
  ASSERT_TRUE(options_.Check().ok());
  PoseRefiner refiner(options_);
  // Bin centres of the 9 × 5 grid the answers start from (40° and 20° apart).
  for (const auto& [truth, start_azimuth, start_elevation] :
       {std::tuple{ViewAngles{52.5, 27.0, 4.0}, 40.0, 30.0},
        std::tuple{ViewAngles{343.0, 13.0, -3.0}, 0.0, 10.0},
        std::tuple{ViewAngles{186.0, 34.0, 2.0}, 200.0, 30.0}}) {
    const std::vector<uint8_t> query = PhotographedMask(*model_, truth, options_.mask_size);
    const RefinedPose refined =
        refiner.Refine(*model_, query.data(), start_azimuth, start_elevation);
    SCOPED_TRACE(truth.azimuth_deg);
    EXPECT_LT(AzimuthDistance(refined.angles.azimuth_deg, truth.azimuth_deg), 3.0);
    EXPECT_LT(RotationErrorDegrees(refined.angles, truth), 5.0);
    EXPECT_GT(refined.iou, 0.8);
    EXPECT_LE(refined.renders, options_.max_renders);
    // The bin centre alone is much further off.
    EXPECT_GT(RotationErrorDegrees({start_azimuth, start_elevation, 0.0}, truth), 5.0);
  }
}

TEST_F(PoseRefinerTest, StaysWithinItsWindows) {
  PoseRefiner refiner(options_);
  const ViewAngles truth{330.0, 30.0, 0.0};
  const std::vector<uint8_t> query = PhotographedMask(*model_, truth, options_.mask_size);
  const RefinedPose refined = refiner.Refine(*model_, query.data(), 0.0, 10.0);
  // The truth lies outside: the answer is the best view inside.
  EXPECT_LE(AzimuthDistance(refined.angles.azimuth_deg, 0.0), options_.azimuth_window);
  EXPECT_LE(std::abs(refined.angles.elevation_deg - 10.0), options_.elevation_window);
  EXPECT_LE(std::abs(refined.angles.inplane_deg), options_.inplane_window);
}

TEST_F(PoseRefinerTest, FitsTheDistanceOfANearAndOfAFarCamera) {
  RefineOptions fitting = options_;
  fitting.fit_distance = true;
  PoseRefiner fixed(options_), fitted(fitting);
  const ViewAngles truth{52.5, 27.0, 4.0};
  // A wide lens, so that the near object fits in the image; a long one, so
  // that the far one is as large.
  for (const auto& [distance, fov] : {std::pair{1.7, 100.0}, std::pair{8.0, 30.0}}) {
    SCOPED_TRACE(distance);
    const cv::Mat1b photograph = Photograph(*model_, truth, distance, 0, fov);
    ASSERT_FALSE(CutByBorder(photograph, QueryMaskOptions())->any());
    const std::vector<uint8_t> query = Normalized(photograph, options_.mask_size);
    const RefinedPose at_default = fixed.Refine(*model_, query.data(), 40.0, 30.0);
    const RefinedPose refined = fitted.Refine(*model_, query.data(), 40.0, 30.0);
    EXPECT_LT(RotationErrorDegrees(refined.angles, truth), 4.0);
    EXPECT_NEAR(std::log(refined.distance / distance), 0.0, std::log(1.3));
    // Perspective the fixed distance cannot give.
    EXPECT_GT(refined.iou, at_default.iou);
  }
}

TEST_F(PoseRefinerTest, AMaskCutByTheImageBorderIsMatchedByRendersCutTheSameWay) {
  PoseRefiner refiner(options_);
  const ViewAngles truth{343.0, 13.0, -3.0};
  // The object's right third lies beyond the image's right border.
  const cv::Mat1b photograph = Photograph(*model_, truth, 3.5, 130);
  const absl::StatusOr<MaskCut> cut = CutByBorder(photograph, QueryMaskOptions());
  ASSERT_TRUE(cut.ok()) << cut.status();
  ASSERT_TRUE(cut->right);
  ASSERT_FALSE(cut->left || cut->top || cut->bottom);
  const std::vector<uint8_t> query = Normalized(photograph, options_.mask_size);
  const RefinedPose refined = refiner.Refine(*model_, query.data(), 0.0, 10.0, *cut);
  const RefinedPose uncut = refiner.Refine(*model_, query.data(), 0.0, 10.0);
  EXPECT_LT(RotationErrorDegrees(refined.angles, truth), 5.0);
  EXPECT_GT(refined.iou, 0.85);
  EXPECT_GT(refined.iou, uncut.iou + 0.05);
}

RefinedPose Pose(double azimuth, double iou, int renders) {
  RefinedPose pose;
  pose.angles.azimuth_deg = azimuth;
  pose.iou = iou;
  pose.renders = renders;
  return pose;
}

TEST(ChooseRefinedTest, EachStartsBestTurnThenTheFirstStartUnlessALaterOneFitsBetterByTheMargin) {
  std::vector<RefinedStart> starts(2);
  starts[0].refined = Pose(10, 0.80, 90);
  starts[0].turned = {Pose(190, 0.81, 1)};
  starts[1].refined = Pose(100, 0.84, 80);
  const auto iou = [](const RefinedPose& pose) { return pose.iou; };
  std::optional<RefinedPose> kept = ChooseRefined(starts, iou, 0.05);
  ASSERT_TRUE(kept);
  EXPECT_EQ(kept->angles.azimuth_deg, 190);  // the first start's turn: 0.84 < 0.81 + 0.05
  EXPECT_EQ(kept->renders, 171);             // every start's renders
  kept = ChooseRefined(starts, iou, 0.02);
  EXPECT_EQ(kept->angles.azimuth_deg, 100);
  // A fit that prefers azimuths near 0 keeps the first start's own pose.
  const auto front = [](const RefinedPose& pose) {
    return pose.iou - 0.001 * AzimuthDistance(pose.angles.azimuth_deg, 0);
  };
  EXPECT_EQ(ChooseRefined(starts, front, 0.05)->angles.azimuth_deg, 10);
  EXPECT_FALSE(ChooseRefined({}, iou, 0.05));
}

TEST(RefineOptionsTest, AreChecked) {
  RefineOptions options;
  options.mask_size = 60;
  EXPECT_FALSE(options.Check().ok());
  options = RefineOptions();
  options.final_step = 0;
  EXPECT_FALSE(options.Check().ok());
  options = RefineOptions();
  options.distance = 1;
  EXPECT_FALSE(options.Check().ok());
  options = RefineOptions();
  options.max_distance = 2;  // below the starting distance
  EXPECT_FALSE(options.Check().ok());
}

TEST(PoseErrorTest, AzimuthWrapsAndRotationIsTheGeodesic) {
  EXPECT_DOUBLE_EQ(AzimuthDistance(350, 10), 20);
  EXPECT_DOUBLE_EQ(AzimuthDistance(10, 350), 20);
  EXPECT_DOUBLE_EQ(AzimuthDistance(90, 270), 180);
  EXPECT_DOUBLE_EQ(WrapAzimuth(-30), 330);
  EXPECT_DOUBLE_EQ(WrapAzimuth(725), 5);
  EXPECT_DOUBLE_EQ(WrapAzimuth(0), 0);
  EXPECT_NEAR(RotationErrorDegrees({10, 0, 0}, {40, 0, 0}), 30, 1e-9);
  EXPECT_NEAR(RotationErrorDegrees({10, 20, 0}, {10, 20, 25}), 25, 1e-9);
  EXPECT_NEAR(RotationErrorDegrees({0, 0, 0}, {180, 0, 0}), 180, 1e-6);
  EXPECT_NEAR(RotationErrorDegrees({123, 45, 6}, {123, 45, 6}), 0, 1e-9);
}

}  // namespace
}  // namespace dmask
