#include "cli/commands.h"

#include <iostream>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "renderer/mask.h"
#include "synth/synth.h"
#include "util/status.h"

namespace dmask {

std::map<std::string, Command> AllCommands() {
  std::map<std::string, Command> commands;
  for (const auto& group : {CacheCommands, DatasetCommands, SynthCommands, MidlevelCommands,
                            PoseCommands, IndexCommands, SceneCommands, ServeCommands}) {
    for (NamedCommand& command : group()) commands.insert(std::move(command));
  }
  return commands;
}

void PrintJson(const nlohmann::json& json) { std::cout << json.dump(2) << "\n"; }

void BindGridBins(Flags* flags, GridSpec* grid) {
  flags->Int("azimuth-bins", &grid->azimuth_bins, 1, GridSpec::kMaxAzimuthBins, "azimuth bins")
      .Int("elevation-bins", &grid->elevation_bins, 1, GridSpec::kMaxElevationBins,
           "elevation bins over [0, 100) degrees");
}

void BindJobs(Flags* flags, int* jobs, const std::string& help) {
  flags->Int("jobs", jobs, 1, kMaxJobs, help).Default("all cores");
}

void BindLearningRate(Flags* flags, double* rate, const std::string& help) {
  flags->Double("learning-rate", rate, 1e-7, 0.5, help).Metavar("LR");
}

void BindSeed(Flags* flags, uint64_t* seed, const std::string& help) {
  flags
      ->Custom("seed", "S", help,
               [seed](const std::string& text) {
                 int64_t value = 0;
                 if (!absl::SimpleAtoi(text, &value) || value < 0 || value > 2147483647) {
                   return UsageError(absl::StrCat(
                       "--seed must be an integer in 0..2147483647, got '", text, "'"));
                 }
                 *seed = static_cast<uint64_t>(value);
                 return absl::OkStatus();
               })
      .Default(absl::StrCat(*seed));
}

void BindDomain(Flags* flags, SynthDomain* domain, const std::string& help) {
  flags
      ->Custom("domain", "D", help,
               [domain](const std::string& text) {
                 absl::StatusOr<SynthDomain> preset = SynthDomain::Preset(text);
                 if (!preset.ok()) return UsageError(preset.status().message());
                 *domain = *std::move(preset);
                 return absl::OkStatus();
               })
      .Default(domain->name);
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
