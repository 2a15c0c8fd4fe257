#pragma once

// Where synthetic cameras come from: a table of real Pix3D cameras (category,
// azimuth, elevation, in-plane angle, field of view across the larger image
// side, how much of that side the object's box fills, and the image's aspect
// ratio), estimated from
// annotation files by `dmask dataset stats FILE --cameras-out TSV`. The
// built-in table is the one of ../shared/pix3d/pix3d_s1_test.json (2,530
// cameras). Draws pick a row and jitter it; thread safe once built.

#include <random>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "dataset/pix3d.h"

namespace dmask {

// Fields of view a table may hold (degrees across the larger side).
constexpr double kMinFovDeg = 10, kMaxFovDeg = 120;

struct CameraDraw {
  std::string category;
  double azimuth_deg = 0;
  double elevation_deg = 0;
  double inplane_deg = 0;
  double fov_deg = 50;  // across the larger image side
  double fill = 0.7;    // box's larger side / image's larger side
  double aspect = 1.0;  // image width / height
};

// The table's text for `samples` (those with a camera and a box); `source`
// goes into its header comment.
std::string CameraPriorTsv(const std::vector<Pix3dSample>& samples, const std::string& source);

class CameraPrior {
 public:
  static absl::StatusOr<CameraPrior> Parse(const std::string& tsv, const std::string& path);
  static absl::StatusOr<CameraPrior> Read(const std::string& path);
  static const CameraPrior& BuiltIn();

  const std::vector<CameraDraw>& rows() const { return rows_; }

  // A row of one of `categories` (all when empty), with azimuth jittered by
  // ±jitter_deg and elevation and in-plane by half that. With
  // `uniform_pose`, azimuth is uniform in [0, 360) and elevation in [0, 60).
  // Fails when no row has one of the categories.
  absl::StatusOr<CameraDraw> Draw(const std::vector<std::string>& categories, bool uniform_pose,
                                  std::mt19937_64* random, double jitter_deg = 5.0) const;

 private:
  std::vector<CameraDraw> rows_;
};

}  // namespace dmask
