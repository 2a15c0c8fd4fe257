#pragma once

// `dmask COMMAND [options]`: the command's --help, its options parsed, its
// run, and the exit status (ExitStatus() in util/args.h: 0; 2 for a usage
// error; 75 when running it again may succeed; 1 for any other failure). In
// dmask, a command that needs the networks (a null run, or needs_network
// true for its options) is handed to dmask-net, beside the running program,
// by execv with the same arguments (cli/network.h); in dmask-net
// (`has_networks`), every command runs here.

#include <map>
#include <string>

#include "cli/commands.h"

namespace dmask {

int Dispatch(int argc, char** argv, const std::map<std::string, Command>& commands,
             bool has_networks);

}  // namespace dmask
