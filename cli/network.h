#pragma once

// dmask-net: the program that runs the commands needing the pose networks
// (features, train-midlevel, eval-midlevel, train, eval, serve --model).
// libtorch, with the hundreds of shared libraries it brings, takes most of a
// second to load; `dmask` links none of it and hands these commands to
// dmask-net, installed beside it, with the same arguments (cli/dispatch.h).
// dmask-net's table is dmask's with the runs below filled in.

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "cli/commands.h"
#include "midlevel/options.h"
#include "pose/pose_model.h"
#include "posenet/options.h"
#include "util/args.h"
#include "util/flags.h"

namespace dmask {

// What the commands dmask-net runs read, bound to their fields: dmask builds
// their help and option sets from these bindings, dmask-net reads them the
// same way (BoundRun). The options structs are torch-free, so dmask links
// them without libtorch. Bound in cli/midlevel_commands.cc and
// cli/pose_commands.cc.

struct FeaturesState {
  std::string dataset, out;
  std::vector<std::string> encoders;          // TASK=PATH, in channel order
  int input_size = EncoderSpec().input_size;  // for every encoder
  FeatureComputeOptions options;
  bool json = false;
};
void BindFeatures(Flags* flags, FeaturesState* state);

struct TrainMidlevelState {
  MidlevelTrainingOptions options;
  bool json = false;
};
void BindTrainMidlevel(Flags* flags, TrainMidlevelState* state);

struct EvalMidlevelState {
  ProxyEvalOptions options;
  std::string sheet, curves;  // pictures to write; empty: none
  bool json = false;
};
void BindEvalMidlevel(Flags* flags, EvalMidlevelState* state);

struct TrainState {
  int stage = 0;                 // 1 or 2
  Stage1TrainingOptions stage1;  // every option but --cache and --candidates
  Stage2TrainingOptions stage2;  // --cache and --candidates; the rest from stage1
  bool json = false;
};
void BindTrain(Flags* flags, TrainState* state);

struct EvalState {
  PoseEvalOptions options;  // model empty: the shipped models/pose
  std::string confusion;    // a folder for the confusion pictures; empty: none
  bool json = false;
};
void BindEval(Flags* flags, EvalState* state);

using NamedRun = std::pair<std::string, RunFunction>;

std::vector<NamedRun> MidlevelRuns();  // features, train-midlevel, eval-midlevel
std::vector<NamedRun> PoseRuns();      // train, eval
std::vector<NamedRun> ServeRuns();     // serve, with --model

// Loads the pose model of `serve --model DIR`, to run as `options` say.
using PoseModelLoader = std::function<absl::StatusOr<std::unique_ptr<const PoseModel>>(
    const std::string& model_dir, const PoseModelOptions& options)>;

// dmask serve; `load` is null in dmask, which hands --model to dmask-net.
absl::Status RunServe(const Args& args, const PoseModelLoader& load);

}  // namespace dmask
