#include "synth/camera_prior.h"

#include <algorithm>
#include <cmath>

#include "util/status.h"

namespace dmask {

extern const char kBuiltInCameraPriorTsv[];

absl::StatusOr<CameraPrior> CameraPrior::Parse(const std::string& tsv, const std::string& path) {
  CameraPrior prior;
  DMASK_ASSIGN_OR_RETURN(prior.rows_, ParseCameraTable(tsv, path));
  return prior;
}

absl::StatusOr<CameraPrior> CameraPrior::Read(const std::string& path) {
  CameraPrior prior;
  DMASK_ASSIGN_OR_RETURN(prior.rows_, ReadCameraTable(path));
  return prior;
}

const CameraPrior& CameraPrior::BuiltIn() {
  static const CameraPrior* const kPrior = [] {
    auto parsed = Parse(kBuiltInCameraPriorTsv, "built-in camera table");
    return new CameraPrior(*std::move(parsed));  // Checked by tests.
  }();
  return *kPrior;
}

absl::StatusOr<CameraRow> CameraPrior::Draw(const std::vector<std::string>& categories,
                                            bool uniform_pose, std::mt19937_64* random,
                                            double jitter_deg) const {
  std::vector<size_t> candidates;
  for (size_t i = 0; i < rows_.size(); ++i) {
    if (categories.empty() ||
        std::find(categories.begin(), categories.end(), rows_[i].category) != categories.end()) {
      candidates.push_back(i);
    }
  }
  if (candidates.empty()) {
    return absl::NotFoundError("no camera in the camera table is of the libraries' categories");
  }
  std::uniform_int_distribution<size_t> pick(0, candidates.size() - 1);
  std::uniform_real_distribution<double> unit(-1, 1);
  CameraRow draw = rows_[candidates[pick(*random)]];
  if (uniform_pose) {
    draw.azimuth_deg = 180 * (unit(*random) + 1);
    draw.elevation_deg = 30 * (unit(*random) + 1);
  } else {
    draw.azimuth_deg += jitter_deg * unit(*random);
    draw.elevation_deg += 0.5 * jitter_deg * unit(*random);
  }
  draw.azimuth_deg = std::fmod(draw.azimuth_deg + 360.0, 360.0);
  draw.inplane_deg += 0.5 * jitter_deg * unit(*random);
  return draw;
}

}  // namespace dmask
