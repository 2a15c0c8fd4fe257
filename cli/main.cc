// dmask: D-mask renderer, cache and tools. `dmask help` lists the commands;
// each group of them is a cli/*_commands.cc. Those that need the pose
// networks run in dmask-net (cli/network.h), so that this program links no
// libtorch and starts in a few tens of milliseconds.

#include "cli/commands.h"
#include "cli/dispatch.h"

int main(int argc, char** argv) {
  return dmask::Dispatch(argc, argv, dmask::AllCommands(), /*has_networks=*/false);
}
