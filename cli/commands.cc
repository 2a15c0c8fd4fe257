#include "cli/commands.h"

#include <iostream>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "util/status.h"

namespace dmask {

std::map<std::string, Command> AllCommands() {
  std::map<std::string, Command> commands;
  for (const auto& group : {CacheCommands, DatasetCommands, SynthCommands, MidlevelCommands,
                            PoseCommands, IndexCommands, ServeCommands}) {
    for (NamedCommand& command : group()) commands.insert(std::move(command));
  }
  return commands;
}

std::set<std::string> With(std::set<std::string> base, std::initializer_list<std::string> more) {
  base.insert(more.begin(), more.end());
  return base;
}

// --azimuth-bins and --elevation-bins into `grid`, whose values are the defaults.
absl::Status ReadGridBins(const Args& args, GridSpec* grid) {
  DMASK_ASSIGN_OR_RETURN(grid->azimuth_bins, args.GetInt("azimuth-bins", grid->azimuth_bins, 1,
                                                         GridSpec::kMaxAzimuthBins));
  DMASK_ASSIGN_OR_RETURN(grid->elevation_bins, args.GetInt("elevation-bins", grid->elevation_bins,
                                                           1, GridSpec::kMaxElevationBins));
  return absl::OkStatus();
}

absl::StatusOr<MeshImportOptions> ImportOptions(const Args& args) {
  MeshImportOptions options;
  if (args.Has("max-triangles")) {
    int64_t value = 0;
    if (!absl::SimpleAtoi(args.Get("max-triangles"), &value) || value <= 0) {
      return UsageError(absl::StrCat("--max-triangles must be a positive integer, got '",
                                     args.Get("max-triangles"), "'"));
    }
    options.max_triangles = value;
  }
  DMASK_ASSIGN_OR_RETURN(options.timeout_seconds,
                         args.GetDouble("import-timeout", options.timeout_seconds, 1, 86400));
  if (absl::Status status = options.Check(); !status.ok()) return UsageError(status.message());
  return options;
}

absl::Status NeedOption(const Args& args, const std::string& name) {
  if (!args.Has(name)) return UsageError(absl::StrCat("--", name, " is required"));
  return absl::OkStatus();
}

void PrintJson(const nlohmann::json& json) { std::cout << json.dump(2) << "\n"; }

absl::StatusOr<std::unique_ptr<CacheReader>> OpenCache(const Args& args) {
  DMASK_RETURN_IF_ERROR(NeedOption(args, "cache"));
  return CacheReader::Open(args.Get("cache"));
}

}  // namespace dmask
