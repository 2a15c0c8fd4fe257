#include "tests/server/pose_server_fixture.h"

#include <cstdlib>
#include <filesystem>

#include "midlevel/compute_features.h"
#include "posenet/stage1.h"
#include "posenet/stage2.h"
#include "posenet/training.h"
#include "tests/posenet/pose_test_data.h"
#include "tests/support/test_support.h"
#include "util/file.h"
#include "util/status.h"

namespace dmask::testing {

absl::Status BuildPoseServerFixture(const std::string& dir) {
  std::filesystem::create_directories(dir);
  DMASK_RETURN_IF_ERROR(WriteBarsDataset(dir + "/data", 60, 7).status());
  // A thin box: the bars model's mesh, for refinement.
  WriteObj(MakeBox({0.1f, 0.6f, 0.1f}), dir + "/bar.obj");
  DMASK_RETURN_IF_ERROR(WriteBarsCache(dir + "/bars.dmask", dir + "/bar.obj"));
  DMASK_RETURN_IF_ERROR(WriteBarsCache(dir + "/no_mesh.dmask"));
  FeatureComputeOptions features;
  features.encoders = {{"normal", "models/midlevel/normal.pt"},
                       {"reshading", "models/midlevel/reshading.pt"}};
  features.progress = false;
  DMASK_RETURN_IF_ERROR(ComputeFeatures(dir + "/data", features, dir + "/data.features").status());
  Stage1TrainingOptions stage1;
  stage1.dataset = dir + "/data";
  stage1.features = dir + "/data.features";
  stage1.out = dir + "/model";
  stage1.net.mask_side = 32;  // as the shipped model's stage 1 (scripts/train_pose.sh)
  stage1.schedule.epochs = 1;
  stage1.schedule.threads = 1;
  stage1.schedule.progress = false;
  stage1.schedule.seed = TrainingSeed();
  DMASK_RETURN_IF_ERROR(TrainStage1(stage1).status());
  Stage2TrainingOptions stage2;
  stage2.dataset = stage1.dataset;
  stage2.features = stage1.features;
  stage2.cache = dir + "/bars.dmask";
  stage2.model = stage1.out;
  stage2.schedule.epochs = 1;
  stage2.schedule.threads = 1;
  stage2.schedule.progress = false;
  stage2.schedule.seed = TrainingSeed();
  DMASK_RETURN_IF_ERROR(TrainStage2(stage2).status());
  return WriteFileAtomically(dir + "/" + kPoseServerFixtureDone, "");
}

std::string SharedPoseServerFixture() {
  const char* dir = std::getenv("DMASK_POSE_SERVER_FIXTURE");
  if (dir == nullptr || !FileExists(std::string(dir) + "/" + kPoseServerFixtureDone)) return "";
  return dir;
}

}  // namespace dmask::testing
