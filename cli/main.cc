// dmask: D-mask renderer, cache and tools. `dmask help` lists the commands;
// each group of them is a cli/*_commands.cc.

#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "cli/commands.h"
#include "util/args.h"

namespace dmask {
namespace {

const std::map<std::string, Command>& Commands() {
  static const auto* const kCommands = [] {
    auto* commands = new std::map<std::string, Command>;
    for (const auto& group : {CacheCommands, DatasetCommands, SynthCommands, MidlevelCommands,
                              PoseCommands, IndexCommands, ServeCommands}) {
      for (NamedCommand& command : group()) commands->insert(std::move(command));
    }
    return commands;
  }();
  return *kCommands;
}

void PrintUsage(std::FILE* stream) {
  std::fprintf(stream, "usage: dmask COMMAND [options]   (dmask COMMAND --help for more)\n\n");
  for (const auto& [name, command] : Commands()) {
    std::fprintf(stream, "  %s\n", command.usage.c_str());
  }
}

int Main(int argc, char** argv) {
  if (argc < 2 || std::string(argv[1]) == "help" || std::string(argv[1]) == "--help") {
    PrintUsage(argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  const std::string name = argv[1];
  auto it = Commands().find(name);
  if (it == Commands().end()) {
    std::fprintf(stderr, "dmask: unknown command '%s' (dmask help lists them)\n", name.c_str());
    return 2;
  }
  const Command& command = it->second;
  std::vector<std::string> rest(argv + 2, argv + argc);
  for (const std::string& arg : rest) {
    if (arg == "--help" || arg == "-h") {
      std::printf("usage: %s\n\n%s", command.usage.c_str(), command.help.c_str());
      return 0;
    }
  }
  auto args = Args::Parse(rest, command.value_options, command.flag_options);
  if (!args.ok()) {
    std::fprintf(stderr, "dmask %s: %s (dmask %s --help)\n", name.c_str(),
                 std::string(args.status().message()).c_str(), name.c_str());
    return 2;
  }
  const absl::Status status = command.run(*args);
  if (!status.ok()) {
    std::fprintf(stderr, "dmask %s: %s\n", name.c_str(), std::string(status.message()).c_str());
    return IsUsageError(status) ? 2 : 1;
  }
  return 0;
}

}  // namespace
}  // namespace dmask

int main(int argc, char** argv) { return dmask::Main(argc, argv); }
