#pragma once

// The `dmask` commands, one file per group (cli/*_commands.cc), and what they
// share. Each group returns its commands with their usage, help and flags,
// beside the functions that run them; cli/dispatch.h dispatches to them.
// The commands that need the pose networks (libtorch) are run by a second
// program, dmask-net (cli/network.h); dmask knows their usage and help.

#include <cstdint>
#include <functional>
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
  // Whether it takes operands (MESH, LIBRARY..., SHARD..., a subcommand):
  // without, a stray word is refused instead of ignored. TakesOperands() sets it.
  bool operands = false;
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
std::vector<NamedCommand> SceneCommands();     // scene walk, scene fuse, scene label
std::vector<NamedCommand> ServeCommands();     // serve

// Every command of the groups above, by name.
std::map<std::string, Command> AllCommands();

// What runs a command: RunBound with `bind` and `run`.
template <typename State>
RunFunction BoundRun(BindFunction<State> bind,
                     absl::Status (*run)(const Args& args, State& state)) {
  return [bind, run](const Args& args) { return RunBound(args, bind, run); };
}

// The command: its help is `description` and the bindings' help, with the
// defaults of a default `State`. A null `run`: dmask-net runs it
// (cli/network.h), with the same bindings.
template <typename State>
Command BoundCommand(std::string usage, std::string description, BindFunction<State> bind,
                     absl::Status (*run)(const Args& args, State& state)) {
  BoundOptions options = DescribeBound(bind);
  Command command;
  command.usage = std::move(usage);
  command.help = std::move(description) + options.help;
  command.value_options = std::move(options.value_options);
  command.flag_options = std::move(options.flag_options);
  if (run != nullptr) command.run = BoundRun(bind, run);
  return command;
}

// JSON on stdout, indented: a command's --json answer.
void PrintJson(const nlohmann::json& json);

// The most threads --jobs takes.
constexpr int kMaxJobs = 1024;
// --jobs N (1..kMaxJobs) bound to `jobs`, whose default means all cores
// (HardwareThreads(), or 0 where the options struct reads 0 so).
void BindJobs(Flags* flags, int* jobs, const std::string& help);
// --learning-rate LR (1e-7..0.5) bound to `rate`.
void BindLearningRate(Flags* flags, double* rate, const std::string& help);
// --seed S (0..2^31 - 1) bound to `seed`.
void BindSeed(Flags* flags, uint64_t* seed, const std::string& help);

// --domain D (a SynthDomain preset) bound to `domain`.
struct SynthDomain;
void BindDomain(Flags* flags, SynthDomain* domain, const std::string& help);

// --azimuth-bins and --elevation-bins bound to `grid`.
void BindGridBins(Flags* flags, GridSpec* grid);
// The grid options (--azimuth-bins, --elevation-bins, --size, --distance,
// --supersampling) bound to `options` (render, precompute).
void BindGrid(Flags* flags, DMaskOptions* options);
// --max-triangles and --import-timeout bound to `options`; `fate` says what
// becomes of a mesh over the limit ("refuse", "skip").
void BindImport(Flags* flags, const std::string& fate, MeshImportOptions* options);

// `command`, taking operands.
inline Command TakesOperands(Command command) {
  command.operands = true;
  return command;
}

// `options.Check()`, its failure a usage error: for options read from flags.
template <typename Options>
absl::Status CheckedOptions(const Options& options) {
  if (absl::Status status = options.Check(); !status.ok()) return UsageError(status.message());
  return absl::OkStatus();
}

}  // namespace dmask
