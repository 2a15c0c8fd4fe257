// dmask-net: dmask's commands, with those that need the pose networks
// (cli/network.h). dmask hands them here; any other command runs here as in
// dmask.

#include "cli/commands.h"
#include "cli/dispatch.h"
#include "cli/network.h"
#include "util/check.h"

int main(int argc, char** argv) {
  std::map<std::string, dmask::Command> commands = dmask::AllCommands();
  for (const auto& runs : {dmask::MidlevelRuns, dmask::PoseRuns, dmask::ServeRuns}) {
    for (dmask::NamedRun& run : runs()) {
      auto it = commands.find(run.first);
      DMASK_CHECK(it != commands.end());
      it->second.run = std::move(run.second);
      it->second.needs_network = nullptr;
    }
  }
  for (const auto& [name, command] : commands) DMASK_CHECK(command.run != nullptr);
  return dmask::Dispatch(argc, argv, commands, /*has_networks=*/true);
}
