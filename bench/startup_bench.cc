// Start-up cost of the command-line programs: the wall time of the whole
// process, from spawn to exit, for the commands people and scripts call
// once per image or per question. Each command runs --warmup times first
// (page cache), then --runs times; a run that does not exit 0 fails the
// benchmark. Prints JSON: per command its argv, min / median / p90 ms, and
// the target it is held to (issue 18: dmask --help and info ≤ 60 ms, one
// retrieve of a 128² mask ≤ 150 ms, dmask-client --help ≤ 40 ms), plus
// dmask-net --help for what a libtorch start costs.
//
//   dmask_startup_bench --bin build --cache out/default.dmask --mask Q.png [--runs 30]

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "bench/bench_util.h"

namespace dmask {
namespace {

// Runs `argv` with its output to /dev/null; the wall seconds, or -1 when it
// could not start or did not exit 0.
double TimedRun(const std::vector<std::string>& argv) {
  std::vector<char*> pointers;
  pointers.reserve(argv.size() + 1);
  for (const std::string& arg : argv) pointers.push_back(const_cast<char*>(arg.c_str()));
  pointers.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, STDERR_FILENO, "/dev/null", O_WRONLY, 0);
  const Clock::time_point start = Clock::now();
  pid_t pid = 0;
  const int spawned = posix_spawn(&pid, pointers[0], &actions, nullptr, pointers.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (spawned != 0) return -1;
  int status = 0;
  if (waitpid(pid, &status, 0) != pid) return -1;
  const double seconds = Seconds(start);
  return WIFEXITED(status) && WEXITSTATUS(status) == 0 ? seconds : -1;
}

struct Case {
  std::string name;
  std::vector<std::string> argv;
  double target_ms;  // 0: none (a reference)
};

int Run(int argc, char** argv) {
  const Args args = ParseArgsOrExit(argc, argv, {"bin", "cache", "mask", "runs", "warmup"}, {});
  for (const char* name : {"bin", "cache", "mask"}) {
    if (!args.Has(name)) {
      std::fprintf(stderr, "%s: --%s is required\n", argv[0], name);
      return 2;
    }
  }
  const int runs = OrExit(args.GetInt("runs", 30, 1, 10000));
  const int warmup = OrExit(args.GetInt("warmup", 3, 0, 100));
  const std::string bin = args.Get("bin");
  const std::string dmask = bin + "/cli/dmask", net = bin + "/cli/dmask-net";
  const std::string client = bin + "/client/dmask-client";
  const std::vector<Case> cases = {
      {"dmask --help", {dmask, "--help"}, 60},
      {"dmask info --cache", {dmask, "info", "--cache", args.Get("cache")}, 60},
      {"dmask retrieve --mask (128x128)",
       {dmask, "retrieve", "--cache", args.Get("cache"), "--mask", args.Get("mask")},
       150},
      {"dmask-client --help", {client, "--help"}, 40},
      {"dmask-net --help (libtorch linked)", {net, "--help"}, 0},
  };
  nlohmann::json results = nlohmann::json::array();
  bool all_met = true;
  for (const Case& c : cases) {
    std::vector<double> ms;
    for (int i = 0; i < warmup + runs; ++i) {
      const double seconds = TimedRun(c.argv);
      if (seconds < 0) {
        std::fprintf(stderr, "%s: '%s' failed (run it by hand to see why)\n", argv[0],
                     c.name.c_str());
        return 1;
      }
      if (i >= warmup) ms.push_back(1000 * seconds);
    }
    const double median = Percentile(ms, 0.5);
    nlohmann::json result = {{"command", c.name},   {"argv", c.argv},
                             {"runs", runs},        {"min_ms", Percentile(ms, 0)},
                             {"median_ms", median}, {"p90_ms", Percentile(ms, 0.9)}};
    if (c.target_ms > 0) {
      result["target_ms"] = c.target_ms;
      result["met"] = median <= c.target_ms;
      all_met = all_met && median <= c.target_ms;
    }
    results.push_back(result);
  }
  std::cout << nlohmann::json({{"commands", results}, {"all_targets_met", all_met}}).dump(2)
            << "\n";
  return 0;
}

}  // namespace
}  // namespace dmask

int main(int argc, char** argv) { return dmask::RunReportingExceptions(argc, argv, dmask::Run); }
