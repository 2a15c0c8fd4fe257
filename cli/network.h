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
#include "pose/pose_model.h"
#include "util/args.h"

namespace dmask {

using NamedRun = std::pair<std::string, RunFunction>;

std::vector<NamedRun> MidlevelRuns();  // features, train-midlevel, eval-midlevel
std::vector<NamedRun> PoseRuns();      // train, eval
std::vector<NamedRun> ServeRuns();     // serve, with --model

// Loads the pose model of `serve --model DIR` with `threads`.
using PoseModelLoader = std::function<absl::StatusOr<std::unique_ptr<const PoseModel>>(
    const std::string& model_dir, int threads)>;

// dmask serve; `load` is null in dmask, which hands --model to dmask-net.
absl::Status RunServe(const Args& args, const PoseModelLoader& load);

}  // namespace dmask
