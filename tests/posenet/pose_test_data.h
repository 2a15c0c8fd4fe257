#pragma once

// Generated pose data for the pose and server tests.

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "renderer/camera.h"

namespace dmask::testing {

// A pix3d.json record of `image` seen from (azimuth, elevation) degrees at
// distance 3, with the given mask, CAD model and category.
nlohmann::json PoseRecord(const std::string& image, const std::string& mask,
                          const std::string& model, const std::string& category, double azimuth,
                          double elevation);

// A copy of the feature file `from` that says its crops were mirrored (the
// same records): the mirrored view of test-time mirroring, to test its
// bookkeeping.
absl::Status CopyFeaturesAsMirrored(const std::string& from, const std::string& to);

// "Bars": one CAD model (kBarsModel, a chair) whose D-mask at azimuth bin a
// is a bar kBarsMaskSize tall and BarWidth(a) wide, at every elevation; and
// a dataset of its photographs: masks with the bar of their azimuth bin
// (64 px tall in 96 × 96 images), grey images.
constexpr int kBarsMaskSize = 64;
constexpr char kBarsModel[] = "model/chair/a/model.obj";
int BarWidth(int azimuth_bin);
cv::Mat1b CenteredBar(int side, int height, int width);

// The cache of the bars model (9 × 5 grid, 64 px masks); with `mesh_path`,
// that file is the model's source (as if its D-masks were rendered from it).
absl::Status WriteBarsCache(const std::string& path, const std::string& mesh_path = "");

struct BarsSample {
  std::string image;
  int azimuth_bin = 0, elevation_bin = 0;
};
// `count` samples under ROOT (pix3d.json, img/, mask/, the model file),
// elevation bins 0..3; seeded.
absl::StatusOr<std::vector<BarsSample>> WriteBarsDataset(const std::string& root, int count,
                                                         unsigned seed);

}  // namespace dmask::testing
