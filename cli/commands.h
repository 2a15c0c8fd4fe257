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
#include "util/flags.h"
#include "util/status.h"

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

// Commands whose options are bound to the fields of a `State` (util/flags.h),
// whose initializers are the defaults. `bind` binds every option of the
// command to its field.
template <typename State>
using BindFunction = void (*)(Flags* flags, State* state);

// A default `State` with the options `args` gives read into it, passed to
// `run`.
template <typename State, typename Run>
absl::Status RunBound(const Args& args, BindFunction<State> bind, const Run& run) {
  State state;
  Flags flags;
  bind(&flags, &state);
  DMASK_RETURN_IF_ERROR(flags.Read(args));
  return run(args, state);
}

// The command: its help is `description` and the bindings' help, with the
// defaults of a default `State`.
template <typename State>
Command BoundCommand(std::string usage, std::string description, BindFunction<State> bind,
                     absl::Status (*run)(const Args& args, State& state)) {
  State defaults;
  Flags flags;
  bind(&flags, &defaults);
  Command command;
  command.usage = std::move(usage);
  command.help = std::move(description) + flags.Help();
  command.value_options = flags.value_options();
  command.flag_options = flags.flag_options();
  command.run = [bind, run](const Args& args) { return RunBound(args, bind, run); };
  return command;
}

// `base` with `more` added: a command's options beyond a shared set.
std::set<std::string> With(std::set<std::string> base, std::initializer_list<std::string> more);

// A usage error (exit status 2) unless --name was given.
absl::Status NeedOption(const Args& args, const std::string& name);

// JSON on stdout, indented: a command's --json answer.
void PrintJson(const nlohmann::json& json);

// --azimuth-bins and --elevation-bins into `grid`, whose values are the defaults.
absl::Status ReadGridBins(const Args& args, GridSpec* grid);

// --azimuth-bins and --elevation-bins bound to `grid`.
void BindGridBins(Flags* flags, GridSpec* grid);
// The grid options (--azimuth-bins, --elevation-bins, --size, --distance,
// --supersampling) bound to `options` (render, precompute).
void BindGrid(Flags* flags, DMaskOptions* options);
// --max-triangles and --import-timeout bound to `options`; `fate` says what
// becomes of a mesh over the limit ("refuse", "skip").
void BindImport(Flags* flags, const std::string& fate, MeshImportOptions* options);

// `options.Check()`, its failure a usage error: for options read from flags.
template <typename Options>
absl::Status CheckedOptions(const Options& options) {
  if (absl::Status status = options.Check(); !status.ok()) return UsageError(status.message());
  return absl::OkStatus();
}

}  // namespace dmask
