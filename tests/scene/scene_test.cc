// The labelling pipeline on the engine's own posed scenes, where the truth
// is known: labels against the true poses and masks, noisy boxes, fusing,
// and bad input.

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <random>

#include "codec/image_io.h"
#include "dataset/pix3d.h"
#include "renderer/camera.h"
#include "scene/boxes.h"
#include "scene/fuse.h"
#include "scene/label.h"
#include "scene/posed_images.h"
#include "synth/walk.h"
#include "tests/support/test_support.h"
#include "util/file.h"

namespace dmask {
namespace {

using Json = nlohmann::json;
using testing::TempDir;

// One small room of the generated furniture, walked on a coarse grid.
WalkOptions SmallWalk(const std::string& library, const std::string& out) {
  WalkOptions options;
  options.libraries = {library};
  options.out = out;
  options.seed = 5;
  options.width = 192;
  options.height = 144;
  options.min_objects = 3;
  options.max_objects = 4;
  options.grid_step_m = 1.0;
  options.orientations = 8;
  options.jobs = 2;
  options.progress = false;
  return options;
}

Json ReadJson(const std::string& path) {
  auto text = ReadFile(path);
  EXPECT_TRUE(text.ok()) << text.status();
  return text.ok() ? Json::parse(*text) : Json();
}

// The walk of one room, made once for every test here.
class SceneTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    const WalkOptions options =
        SmallWalk(testing::WriteFurnitureLibrary(*dir_ / "library"), *dir_ / "walk");
    const absl::StatusOr<WalkSummary> summary = RunWalk(options);
    ASSERT_TRUE(summary.ok()) << summary.status();
    ASSERT_GT(summary->object_views, 20);
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static std::string Scene() { return *dir_ / "walk/scenes/000"; }

  static LabelScene ReadScene(const std::string& poses) {
    LabelScene scene;
    scene.name = "room";
    absl::StatusOr<PosedImageSet> set = ReadPosedImages(poses);
    EXPECT_TRUE(set.ok()) << set.status();
    if (set.ok()) scene.images = *std::move(set);
    absl::StatusOr<std::vector<LabelledBox>> boxes =
        ReadLabelCloudFile(Scene() + "/labels/scene.json", RotationUnit::kDegrees);
    EXPECT_TRUE(boxes.ok()) << boxes.status();
    if (boxes.ok()) scene.boxes = *std::move(boxes);
    return scene;
  }

  static LabelOptions Options(const std::string& out) {
    LabelOptions options;
    options.out = out;
    options.jobs = 2;
    options.progress = false;
    return options;
  }

  static TempDir* dir_;
};

TempDir* SceneTest::dir_ = nullptr;

double AngleGap(double a, double b) {
  const double gap = std::fmod(std::abs(a - b), 360.0);
  return std::min(gap, 360.0 - gap);
}

TEST_F(SceneTest, LabelsOfUnoccludedUntruncatedObjectsEqualTheEnginesTruth) {
  const absl::StatusOr<LabelSummary> summary =
      RunLabel({ReadScene(Scene() + "/sparse")}, Options(*dir_ / "labels"));
  ASSERT_TRUE(summary.ok()) << summary.status();
  EXPECT_GT(summary->labelled, 10);
  EXPECT_LT(summary->epnp_max_deg, 1e-6);  // exact corners: EPnP is exact
  const Json scene = ReadJson(Scene() + "/scene.json");
  std::map<std::pair<std::string, int>, Json> truth;
  for (const Json& view : scene["views"]) {
    for (const Json& object : view["objects"]) {
      truth[{view["image"].get<std::string>() + ".jpg", object["object"].get<int>()}] = object;
    }
  }
  int clean = 0;
  std::vector<double> ious;
  for (const Json& record : ReadJson(*dir_ / "labels/pix3d.json")) {
    const auto found =
        truth.find({record["source_image"].get<std::string>(), record["box"].get<int>()});
    ASSERT_NE(found, truth.end()) << record.dump();
    const Json& true_view = found->second;
    // The mask rendered at the labelled pose, less what the depth hides,
    // against the engine's instance mask of that object.
    absl::StatusOr<cv::Mat> mask =
        ReadImage(*dir_ / ("labels/" + record["mask"].get<std::string>()), cv::IMREAD_GRAYSCALE);
    absl::StatusOr<cv::Mat> instances =
        ReadImage(Scene() + "/instances/" +
                      record["source_image"].get<std::string>().substr(
                          0, record["source_image"].get<std::string>().size() - 4) +
                      ".png",
                  cv::IMREAD_GRAYSCALE);
    ASSERT_TRUE(mask.ok() && instances.ok());
    const cv::Mat1b object = *instances == record["box"].get<int>() + 1;
    const cv::Mat1b labelled = *mask > 0;
    ious.push_back(static_cast<double>(cv::countNonZero(object & labelled)) /
                   cv::countNonZero(object | labelled));
    if (record["truncated"].get<bool>() || record["occluded"].get<bool>() ||
        record["slightly_occluded"].get<bool>()) {
      continue;
    }
    ++clean;
    EXPECT_LE(AngleGap(record["azimuth"], true_view["azimuth"]), 0.5) << record.dump();
    EXPECT_LE(std::abs(record["elevation"].get<double>() - true_view["elevation"].get<double>()),
              0.5)
        << record.dump();
    EXPECT_LE(AngleGap(record["inplane"], true_view["inplane"]), 0.5) << record.dump();
  }
  EXPECT_GT(clean, 5);
  std::sort(ious.begin(), ious.end());
  // Exact depth and the true models: the masks agree but for pixels on edges.
  EXPECT_GT(ious[ious.size() / 2], 0.95);
  EXPECT_GT(ious[ious.size() / 10], 0.8);
  // Every dmask tool reads the result as a Pix3D dataset.
  const absl::StatusOr<Pix3dDataset> dataset = OpenPix3dDataset(*dir_ / "labels");
  ASSERT_TRUE(dataset.ok()) << dataset.status();
  EXPECT_EQ(static_cast<int64_t>(dataset->samples.size()), summary->labelled);
  const absl::StatusOr<std::vector<Pix3dSample>> split =
      ReadPix3dAnnotations(*dir_ / "labels/splits/pix3d_s1_test.json");
  ASSERT_TRUE(split.ok()) << split.status();
}

TEST_F(SceneTest, TheEnginesPoseFileAndColmapsGiveTheSameLabels) {
  ASSERT_TRUE(RunLabel({ReadScene(Scene() + "/sparse")}, Options(*dir_ / "colmap")).ok());
  ASSERT_TRUE(RunLabel({ReadScene(Scene() + "/scene.json")}, Options(*dir_ / "engine")).ok());
  const Json colmap = ReadJson(*dir_ / "colmap/pix3d.json");
  const Json engine = ReadJson(*dir_ / "engine/pix3d.json");
  ASSERT_EQ(colmap.size(), engine.size());
  for (size_t k = 0; k < colmap.size(); ++k) {
    EXPECT_EQ(colmap[k]["source_image"], engine[k]["source_image"]);
    EXPECT_NEAR(colmap[k]["azimuth"].get<double>(), engine[k]["azimuth"].get<double>(), 1e-6);
  }
}

TEST_F(SceneTest, NoisyBoxesMoveTheLabelsByAFewDegrees) {
  LabelScene exact = ReadScene(Scene() + "/sparse");
  LabelScene noisy = exact;
  std::mt19937_64 random(7);
  std::uniform_real_distribution<double> unit(-1, 1);
  // An annotator's error: ±2 cm centre, ±2° yaw, ±3 % size.
  for (LabelledBox& box : noisy.boxes) {
    box.centroid += 0.02 * Eigen::Vector3d(unit(random), unit(random), unit(random));
    box.rotations_deg.z() += 2 * unit(random);
    for (int k = 0; k < 3; ++k) box.dimensions[k] *= 1 + 0.03 * unit(random);
  }
  ASSERT_TRUE(RunLabel({exact}, Options(*dir_ / "exact")).ok());
  ASSERT_TRUE(RunLabel({noisy}, Options(*dir_ / "noisy")).ok());
  std::map<std::pair<std::string, int>, Json> exact_records;
  for (const Json& record : ReadJson(*dir_ / "exact/pix3d.json")) {
    exact_records[{record["source_image"], record["box"]}] = record;
  }
  double worst_azimuth = 0, sum_azimuth = 0;
  int compared = 0;
  for (const Json& record : ReadJson(*dir_ / "noisy/pix3d.json")) {
    const auto found = exact_records.find({record["source_image"], record["box"]});
    if (found == exact_records.end()) continue;
    const double gap = AngleGap(record["azimuth"], found->second["azimuth"]);
    worst_azimuth = std::max(worst_azimuth, gap);
    sum_azimuth += gap;
    ++compared;
  }
  ASSERT_GT(compared, 10);
  EXPECT_GT(sum_azimuth / compared, 0.05);  // the noise shows
  EXPECT_LT(worst_azimuth, 8.0);            // and stays near the yaw error
}

TEST_F(SceneTest, FusingGivesTheSameCloudForAnyJobsInsideTheRoom) {
  absl::StatusOr<PosedImageSet> set = ReadPosedImages(Scene() + "/scene.json");
  ASSERT_TRUE(set.ok()) << set.status();
  FuseOptions options;
  options.progress = false;
  options.jobs = 1;
  const absl::StatusOr<FuseSummary> one = FusePointCloud(*set, options, *dir_ / "one.ply");
  options.jobs = 2;
  const absl::StatusOr<FuseSummary> two = FusePointCloud(*set, options, *dir_ / "two.ply");
  ASSERT_TRUE(one.ok() && two.ok()) << one.status() << two.status();
  EXPECT_GT(one->points, 1000);
  EXPECT_EQ(*ReadFile(*dir_ / "one.ply"), *ReadFile(*dir_ / "two.ply"));
  // Every point lies in the room (walls, floor, ceiling and furniture).
  const Json room = ReadJson(Scene() + "/scene.json")["room"];
  const std::string ply = *ReadFile(*dir_ / "one.ply");
  const size_t body = ply.find("end_header\n") + 11;
  for (int64_t k = 0; k < one->points; k += 97) {
    float xyz[3];
    std::memcpy(xyz, ply.data() + body + k * 15, sizeof(xyz));
    EXPECT_LE(std::abs(xyz[0]), room["half_x"].get<double>() + 0.05);
    EXPECT_LE(std::abs(xyz[1]), room["half_y"].get<double>() + 0.05);
    EXPECT_GE(xyz[2], -0.05);
    EXPECT_LE(xyz[2], room["ceiling"].get<double>() + 0.05);
  }
}

TEST_F(SceneTest, BadBoxesAndPosesAreRefusedByName) {
  const std::string boxes = *dir_ / "bad_boxes.json";
  testing::WriteFile(boxes, R"({"objects": [{"name": "chair", "centroid": {"x": 0, "y": 0, "z": 0},
      "dimensions": {"length": 0, "width": 1, "height": 1}, "rotations": {"x": 0, "y": 0, "z": 0}}]})");
  absl::StatusOr<std::vector<LabelledBox>> read = ReadLabelCloudFile(boxes, RotationUnit::kDegrees);
  ASSERT_FALSE(read.ok());
  EXPECT_NE(read.status().message().find("bad_boxes.json: objects[0] ('chair')"), std::string::npos)
      << read.status();

  // COLMAP files naming an image that is not there, and a NaN in a pose.
  const std::string sparse = *dir_ / "bad/sparse";
  ASSERT_TRUE(MakeDirectories(*dir_ / "bad/images").ok());
  ASSERT_TRUE(MakeDirectories(sparse).ok());
  testing::WriteFile(sparse + "/cameras.txt", "1 PINHOLE 64 48 50 50 32 24\n");
  testing::WriteFile(sparse + "/images.txt", "1 1 0 0 0 0 0 0 1 missing.jpg\n\n");
  absl::StatusOr<PosedImageSet> set = ReadPosedImages(sparse);
  ASSERT_FALSE(set.ok());
  EXPECT_EQ(set.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(set.status().message().find("missing.jpg"), std::string::npos) << set.status();
  testing::WriteFile(*dir_ / "bad/images/here.jpg", "");
  testing::WriteFile(sparse + "/images.txt", "1 1 0 0 0 nan 0 0 1 here.jpg\n\n");
  set = ReadPosedImages(sparse);
  ASSERT_FALSE(set.ok());
  EXPECT_NE(set.status().message().find("images.txt:1"), std::string::npos) << set.status();
  testing::WriteFile(sparse + "/images.txt", "1 1 0 0 0 0 0 0 2 here.jpg\n\n");
  set = ReadPosedImages(sparse);
  ASSERT_FALSE(set.ok());
  EXPECT_NE(set.status().message().find("camera 2"), std::string::npos) << set.status();
  testing::WriteFile(sparse + "/cameras.txt", "1 OPENCV 64 48 50 50 32 24 0.1 0 0 0\n");
  set = ReadPosedImages(sparse);
  ASSERT_FALSE(set.ok());
  EXPECT_NE(set.status().message().find("OPENCV"), std::string::npos) << set.status();

  // A box of a category Pix3D does not have.
  LabelScene scene = ReadScene(Scene() + "/sparse");
  scene.boxes[0].category = "lamp";
  const absl::StatusOr<LabelSummary> labelled = RunLabel({scene}, Options(*dir_ / "lamp"));
  ASSERT_FALSE(labelled.ok());
  EXPECT_NE(labelled.status().message().find("'lamp' is not a Pix3D category"), std::string::npos)
      << labelled.status();
  EXPECT_FALSE(FileExists(*dir_ / "lamp/pix3d.json"));
}

TEST_F(SceneTest, ARerunOfTheWalkMakesNothingAndOtherOptionsAreRefused) {
  WalkOptions options = SmallWalk(*dir_ / "library", *dir_ / "walk");
  const absl::StatusOr<WalkSummary> again = RunWalk(options);
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->rendered_scenes, 0);
  options.orientations = 4;
  EXPECT_EQ(RunWalk(options).status().code(), absl::StatusCode::kFailedPrecondition);
}

}  // namespace
}  // namespace dmask
