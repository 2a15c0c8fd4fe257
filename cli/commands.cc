#include "cli/commands.h"

#include <iostream>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "renderer/mask.h"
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

absl::Status NeedOption(const Args& args, const std::string& name) {
  if (!args.Has(name)) return UsageError(absl::StrCat("--", name, " is required"));
  return absl::OkStatus();
}

void PrintJson(const nlohmann::json& json) { std::cout << json.dump(2) << "\n"; }

void BindGridBins(Flags* flags, GridSpec* grid) {
  flags->Int("azimuth-bins", &grid->azimuth_bins, 1, GridSpec::kMaxAzimuthBins, "azimuth bins")
      .Int("elevation-bins", &grid->elevation_bins, 1, GridSpec::kMaxElevationBins,
           "elevation bins over [0, 100) degrees");
}

void BindGrid(Flags* flags, DMaskOptions* options) {
  BindGridBins(flags, &options->grid);
  flags->Int("size", &options->mask_size, kMinMaskSize, kMaxMaskSize, "mask side in pixels")
      .Metavar("S")
      .Double("distance", &options->distance, 1.0 + 1e-9, 1000.0,
              "camera distance in bounding-sphere radii")
      .Metavar("D")
      .Int("supersampling", &options->supersampling, 1, 16, "N x N samples in each border pixel");
}

void BindImport(Flags* flags, const std::string& fate, MeshImportOptions* options) {
  flags
      ->Custom("max-triangles", "N", fate + " meshes with more triangles",
               [options](const std::string& text) {
                 int64_t value = 0;
                 if (!absl::SimpleAtoi(text, &value) || value <= 0) {
                   return UsageError(absl::StrCat(
                       "--max-triangles must be a positive integer, got '", text, "'"));
                 }
                 options->max_triangles = value;
                 return absl::OkStatus();
               })
      .Default(absl::StrCat(options->max_triangles))
      .Double("import-timeout", &options->timeout_seconds, 1, 86400,
              fate == "skip" ? "skip a model whose import takes over S seconds"
                             : "give up on an import after S seconds")
      .Metavar("S");
}

}  // namespace dmask
