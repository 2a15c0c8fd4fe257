#pragma once

// Where synthetic cameras come from: a table of real Pix3D cameras
// (dataset/camera_table.h). The built-in table is the one of
// ../shared/pix3d/pix3d_s1_test.json (2,530 cameras). Draws pick a row and
// jitter it; thread safe once built.

#include <random>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "dataset/camera_table.h"

namespace dmask {

class CameraPrior {
 public:
  static absl::StatusOr<CameraPrior> Parse(const std::string& tsv, const std::string& path);
  static absl::StatusOr<CameraPrior> Read(const std::string& path);
  static const CameraPrior& BuiltIn();

  const std::vector<CameraRow>& rows() const { return rows_; }

  // A row of one of `categories` (all when empty), with azimuth jittered by
  // ±jitter_deg and elevation and in-plane by half that. With
  // `uniform_pose`, azimuth is uniform in [0, 360) and elevation in [0, 60).
  // Fails when no row has one of the categories.
  absl::StatusOr<CameraRow> Draw(const std::vector<std::string>& categories, bool uniform_pose,
                                 std::mt19937_64* random, double jitter_deg = 5.0) const;

 private:
  std::vector<CameraRow> rows_;
};

}  // namespace dmask
