#pragma once

// A picture of a labelled multi-view dataset (label.h): tiles of records
// spread over it, each the photograph with the object's mask tinted, its 3D
// box's projected edges drawn and its front face marked, captioned with the
// category and the labelled angles.

#include <opencv2/core.hpp>
#include <string>

#include "absl/status/statusor.h"

namespace dmask {

// `count` records spread evenly over ROOT/pix3d.json, `columns` to a row,
// each tile `tile` pixels wide.
absl::StatusOr<cv::Mat3b> LabelContactSheet(const std::string& root, int count, int columns,
                                            int tile);

}  // namespace dmask
