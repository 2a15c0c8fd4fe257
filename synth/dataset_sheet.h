#pragma once

// A picture of a synthetic dataset: one row per image with the photograph,
// its masks (visible filled, amodal outlined, predicted), normals,
// re-shading and depth, labelled with category and angles.

#include <opencv2/core.hpp>
#include <string>

#include "absl/status/statusor.h"

namespace dmask {

// `count` images spread evenly over ROOT/pix3d.json, each tile `tile` pixels.
absl::StatusOr<cv::Mat3b> DatasetContactSheet(const std::string& root, int count, int tile);

}  // namespace dmask
