#pragma once

// A table of real cameras, one row per annotated photograph: its category,
// the spec's azimuth, elevation and in-plane angle, the field of view across
// the larger image side, how much of that side the object's box fills, and
// the image's aspect ratio. Written from annotation files by `dmask dataset
// stats FILE --cameras-out TSV`; read by the synthetic engine (where its
// cameras come from, synth/camera_prior.h) and by the mask-alone pose (how
// often each view is photographed, dataset/view_prior.h).
//
// The format: tab-separated, '#' lines are comments, seven fields per row
// (category azimuth_deg elevation_deg inplane_deg fov_deg fill aspect).

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "dataset/pix3d.h"

namespace dmask {

// Fields of view a table may hold (degrees across the larger side). Some
// Pix3D annotations give focal lengths of metres (fields of view under a
// degree): not a photograph's lens, so such samples are left out.
constexpr double kMinFovDeg = 10, kMaxFovDeg = 120;

struct CameraRow {
  std::string category;
  double azimuth_deg = 0;
  double elevation_deg = 0;
  double inplane_deg = 0;
  double fov_deg = 50;  // across the larger image side
  double fill = 0.7;    // box's larger side / image's larger side
  double aspect = 1.0;  // image width / height
};

// The table's text for `samples` (those with a camera, a box and a field of
// view in range); `source` goes into its header comment, with the counts left
// out.
std::string CameraTableTsv(const std::vector<Pix3dSample>& samples, const std::string& source);

// At least one row; an error names `path` and the line at fault.
absl::StatusOr<std::vector<CameraRow>> ParseCameraTable(const std::string& tsv,
                                                        const std::string& path);
absl::StatusOr<std::vector<CameraRow>> ReadCameraTable(const std::string& path);

}  // namespace dmask
