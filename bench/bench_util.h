#pragma once

// Small helpers the benchmarks share.

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <set>
#include <string>
#include <vector>

#include "util/args.h"

namespace dmask {

using Clock = std::chrono::steady_clock;

// Seconds since `start`.
inline double Seconds(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// The p-quantile (0 ≤ p ≤ 1) of `values` by the nearest-rank rule; 0 when empty.
inline double Percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0;
  std::sort(values.begin(), values.end());
  return values[std::min(values.size() - 1, static_cast<size_t>(p * values.size()))];
}

// A benchmark's command line (util/args.h), or exit status 2 with the reason.
inline Args ParseArgsOrExit(int argc, char** argv, const std::set<std::string>& value_options,
                            const std::set<std::string>& flag_options) {
  auto args =
      Args::Parse(std::vector<std::string>(argv + 1, argv + argc), value_options, flag_options);
  if (!args.ok()) {
    std::fprintf(stderr, "%s: %s\n", argv[0], std::string(args.status().message()).c_str());
    std::exit(2);
  }
  return *std::move(args);
}

// A checked value of a parsed option, or exit status 2 with the reason.
template <typename T>
T OrExit(absl::StatusOr<T> value) {
  if (!value.ok()) {
    std::fprintf(stderr, "%s\n", std::string(value.status().message()).c_str());
    std::exit(2);
  }
  return *std::move(value);
}

// A benchmark's main: `run`, with an exception (nlohmann::json, libtorch,
// the standard library) reported on one line and exit status 2.
inline int RunReportingExceptions(int argc, char** argv, int (*run)(int, char**)) {
  try {
    return run(argc, argv);
  } catch (const std::exception& error) {
    std::fprintf(stderr, "%s: %s\n", argv[0], error.what());
    return 2;
  }
}

}  // namespace dmask
