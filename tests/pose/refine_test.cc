#include "pose/refine.h"

#include <gtest/gtest.h>

#include <fstream>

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

// The object's mask as a photograph shows it: a pinhole camera nearer than
// the D-masks' and off-centre in a larger image.
std::vector<uint8_t> PhotographedMask(const ModelMesh& model, const ViewAngles& truth,
                                      int mask_size) {
  const CameraFrame camera =
      CameraFrame::Spec(truth.azimuth_deg, truth.elevation_deg, 3.5, truth.inplane_deg);
  Intrinsics intrinsics = Intrinsics::FromVerticalFov(45, 320, 240);
  intrinsics.cx += 30;
  const auto images = model.caster->Render(camera, intrinsics, false);
  EXPECT_TRUE(images.ok()) << images.status();
  QueryMaskOptions options;
  options.mask_size = mask_size;
  auto mask = NormalizeMask(images->silhouette, options);
  EXPECT_TRUE(mask.ok()) << mask.status();
  return *mask;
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
  const RefineOptions options_;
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
}

TEST(PoseErrorTest, AzimuthWrapsAndRotationIsTheGeodesic) {
  EXPECT_DOUBLE_EQ(AzimuthDistance(350, 10), 20);
  EXPECT_DOUBLE_EQ(AzimuthDistance(10, 350), 20);
  EXPECT_DOUBLE_EQ(AzimuthDistance(90, 270), 180);
  EXPECT_NEAR(RotationErrorDegrees({10, 0, 0}, {40, 0, 0}), 30, 1e-9);
  EXPECT_NEAR(RotationErrorDegrees({10, 20, 0}, {10, 20, 25}), 25, 1e-9);
  EXPECT_NEAR(RotationErrorDegrees({0, 0, 0}, {180, 0, 0}), 180, 1e-6);
  EXPECT_NEAR(RotationErrorDegrees({123, 45, 6}, {123, 45, 6}), 0, 1e-9);
}

TEST(ModelMeshesTest, FindsTheSourceAndRefusesAChangedOrMissingOne) {
  Fixture fixture;
  ModelMeshes meshes(1);
  const auto first = meshes.Get(fixture.record);
  ASSERT_TRUE(first.ok()) << first.status();
  EXPECT_FALSE((*first)->mesh.triangles.empty());
  const auto again = meshes.Get(fixture.record);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(first->get(), again->get());  // kept

  CachedModel other = fixture.record;
  other.id = "changed";
  std::ofstream(fixture.path, std::ios::app) << "v 2 2 2\n";
  const auto changed = meshes.Get(other);
  EXPECT_EQ(changed.status().code(), absl::StatusCode::kFailedPrecondition) << changed.status();
  EXPECT_NE(changed.status().message().find(fixture.path), std::string::npos);

  other.id = "gone";
  other.source_path = fixture.dir / "missing.obj";
  EXPECT_EQ(meshes.Get(other).status().code(), absl::StatusCode::kNotFound);
  other.source_path = fixture.dir / "missing.sh3f:entry/model.obj";
  EXPECT_EQ(meshes.Get(other).status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace dmask
