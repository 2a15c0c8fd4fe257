#pragma once

// Pictures of a cache: PNG export in the layout the paper's code reads, and
// contact sheets.

#include <opencv2/core.hpp>
#include <string>

#include "absl/status/statusor.h"
#include "cache/cache.h"

namespace dmask {

// The folder name of a model id in exports: '/' becomes "__".
std::string ExportName(const std::string& id);

// Writes {category}/{ExportName(id)}/azimuth_{a}_Elevation{e}.png (8-bit,
// 0 or 255) for every model; returns the number of files written.
absl::StatusOr<int64_t> ExportPngs(const CacheReader& cache, const std::string& directory);

// Writes one model's grid as azimuth_{a}_Elevation{e}.png into `directory`.
absl::Status WriteGridPngs(const uint8_t* grid, const DMaskOptions& options,
                           const std::string& directory);

// All views of one grid in one picture: a row per elevation bin (top: lowest),
// a column per azimuth bin, labelled.
cv::Mat3b ContactSheet(const uint8_t* grid, const DMaskOptions& options, const std::string& title);

}  // namespace dmask
