#include "cli/dispatch.h"

#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <vector>

#include "util/args.h"

namespace dmask {
namespace {

constexpr char kNetworkProgram[] = "dmask-net";

void PrintUsage(const std::map<std::string, Command>& commands, std::FILE* stream) {
  std::fprintf(stream, "usage: dmask COMMAND [options]   (dmask COMMAND --help for more)\n\n");
  for (const auto& [name, command] : commands) {
    std::fprintf(stream, "  %s\n", command.usage.c_str());
  }
}

// Replaces this process with dmask-net given the same arguments; returns
// only when that fails.
int RunInNetworkProgram(const std::string& name, char** argv) {
  std::error_code error;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", error);
  const std::string program = (self.parent_path() / kNetworkProgram).string();
  std::fflush(nullptr);
  if (!error) execv(program.c_str(), argv);
  std::fprintf(stderr, "dmask %s: needs the pose networks, run by %s, which cannot start: %s\n",
               name.c_str(), program.c_str(),
               error ? error.message().c_str() : std::strerror(errno));
  return 1;
}

}  // namespace

int Dispatch(int argc, char** argv, const std::map<std::string, Command>& commands,
             bool has_networks) {
  if (argc < 2 || std::string(argv[1]) == "help" || std::string(argv[1]) == "--help") {
    PrintUsage(commands, argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  // A command group's subcommand is one command of two words ("scene fuse").
  std::string name = argv[1];
  int first = 2;
  if (argc > 2 && commands.count(name + " " + argv[2]) > 0) {
    name = name + " " + argv[2];
    first = 3;
  }
  auto it = commands.find(name);
  if (it == commands.end()) {
    std::string subcommands;
    for (const auto& [other, command] : commands) {
      if (other.rfind(name + " ", 0) == 0) {
        subcommands += (subcommands.empty() ? "" : ", ") + other.substr(name.size() + 1);
      }
    }
    if (!subcommands.empty()) {
      std::fprintf(stderr, "dmask %s: needs a subcommand: %s (dmask %s SUBCOMMAND --help)\n",
                   name.c_str(), subcommands.c_str(), name.c_str());
      return 2;
    }
    std::fprintf(stderr, "dmask: unknown command '%s' (dmask help lists them)\n", name.c_str());
    return 2;
  }
  const Command& command = it->second;
  std::vector<std::string> rest(argv + first, argv + argc);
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
  if (!command.operands && !args->positionals().empty()) {
    std::fprintf(stderr, "dmask %s: takes no operands, got '%s' (dmask %s --help)\n", name.c_str(),
                 args->positionals()[0].c_str(), name.c_str());
    return 2;
  }
  if (!has_networks &&
      (command.run == nullptr || (command.needs_network && command.needs_network(*args)))) {
    return RunInNetworkProgram(name, argv);
  }
  const absl::Status status = command.run(*args);
  if (!status.ok()) {
    std::fprintf(stderr, "dmask %s: %s\n", name.c_str(), std::string(status.message()).c_str());
    return ExitStatus(status);
  }
  return 0;
}

}  // namespace dmask
