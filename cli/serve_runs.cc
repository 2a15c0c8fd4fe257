// dmask serve --model: the server with the two-stage pose model (dmask-net).

#include "cli/network.h"
#include "posenet/pose_estimator.h"

namespace dmask {

std::vector<NamedRun> ServeRuns() {
  return {{"serve", [](const Args& args) {
             return RunServe(args,
                             [](const std::string& model_dir, const PoseModelOptions& options)
                                 -> absl::StatusOr<std::unique_ptr<const PoseModel>> {
                               return PoseEstimator::Load(model_dir, options);
                             });
           }}};
}

}  // namespace dmask
