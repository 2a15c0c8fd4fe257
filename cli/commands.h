#pragma once

// The `dmask` commands, one file per group (cli/*_commands.cc), and what they
// share. Each group returns its commands with their usage, help and flags,
// beside the functions that run them; cli/dispatch.h dispatches to them.
// The commands that need the pose networks (libtorch) are run by a second
// program, dmask-net (cli/network.h); dmask knows their usage and help.

#include <functional>
#include <initializer_list>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "cache/cache.h"
#include "renderer/camera.h"
#include "renderer/mesh_io.h"
#include "util/args.h"

namespace dmask {

using RunFunction = std::function<absl::Status(const Args&)>;

struct Command {
  std::string usage;  // first line of --help
  std::string help;   // the rest
  std::set<std::string> value_options;
  std::set<std::string> flag_options;
  // Null for a command that needs the networks: dmask-net runs it.
  RunFunction run;
  // For a command that runs here but needs the networks with some options
  // (serve --model): whether these do. Null: never.
  std::function<bool(const Args&)> needs_network = nullptr;
};
using NamedCommand = std::pair<std::string, Command>;

std::vector<NamedCommand>
CacheCommands();  // render, precompute, verify, info, export, merge, sheet
std::vector<NamedCommand> DatasetCommands();   // dataset, plot
std::vector<NamedCommand> SynthCommands();     // synth
std::vector<NamedCommand> MidlevelCommands();  // features, train-midlevel, eval-midlevel
std::vector<NamedCommand> PoseCommands();      // train, eval, pose
std::vector<NamedCommand> IndexCommands();     // index, retrieve
std::vector<NamedCommand> ServeCommands();     // serve

// Every command of the groups above, by name.
std::map<std::string, Command> AllCommands();

// `base` with `more` added: a command's options beyond a shared set.
std::set<std::string> With(std::set<std::string> base, std::initializer_list<std::string> more);

// A usage error (exit status 2) unless --name was given.
absl::Status NeedOption(const Args& args, const std::string& name);

// JSON on stdout, indented: a command's --json answer.
void PrintJson(const nlohmann::json& json);

// --azimuth-bins and --elevation-bins into `grid`, whose values are the defaults.
absl::Status ReadGridBins(const Args& args, GridSpec* grid);

// --max-triangles and --import-timeout (render, precompute, synth).
absl::StatusOr<MeshImportOptions> ImportOptions(const Args& args);

// The cache --cache names (required).
absl::StatusOr<std::unique_ptr<CacheReader>> OpenCache(const Args& args);

}  // namespace dmask
