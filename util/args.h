#pragma once

// Command-line arguments of one subcommand: positionals, "--name value",
// "--name=value" and boolean "--flag". Every option must be declared; a
// misspelt one is an error, not silently ignored.

#include <map>
#include <set>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace dmask {

// An error in the command line itself (exit status 2), as opposed to a
// failure while doing the work (exit status 1).
absl::Status UsageError(absl::string_view message);
bool IsUsageError(const absl::Status& status);

// The exit status a command's result gives: 0 when ok; 2 for a usage error;
// kExitTryAgain for UNAVAILABLE (the machine failed, or another run holds
// what this one needs: running it again may succeed; schedulers retry on any
// non-zero status); 1 for any other failure.
constexpr int kExitTryAgain = 75;  // EX_TEMPFAIL of sysexits.h
int ExitStatus(const absl::Status& status);

class Args {
 public:
  static absl::StatusOr<Args> Parse(const std::vector<std::string>& argv,
                                    const std::set<std::string>& value_options,
                                    const std::set<std::string>& flag_options);

  const std::vector<std::string>& positionals() const { return positionals_; }
  bool Has(const std::string& name) const;
  // The last value given for --name.
  std::string Get(const std::string& name, const std::string& fallback = "") const;
  // Every value given for a repeatable --name, in order.
  std::vector<std::string> GetAll(const std::string& name) const;
  absl::StatusOr<int> GetInt(const std::string& name, int fallback, int min, int max) const;
  absl::StatusOr<double> GetDouble(const std::string& name, double fallback, double min,
                                   double max) const;

 private:
  std::vector<std::string> positionals_;
  std::map<std::string, std::string> values_;
  std::map<std::string, std::vector<std::string>> all_values_;
  std::set<std::string> flags_;
};

}  // namespace dmask
