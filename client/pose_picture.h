#pragma once

// A picture of one EstimatePose answer, for a person to look at: the image
// with the object's box and mask, the chosen D-mask of the CAD model, and the
// angles (binned, and refined when the answer has them) as text.

#include <opencv2/core.hpp>
#include <string>

#include "absl/status/statusor.h"
#include "dmask/v1/dmask.pb.h"

namespace dmask {

// `image` and `mask` as sent (encoded); `box` empty for the mask's box;
// `estimate` with its D-mask as PNG.
absl::StatusOr<cv::Mat3b> PosePicture(const std::string& image, const std::string& mask,
                                      const cv::Rect2d& box, const v1::PoseEstimate& estimate);

}  // namespace dmask
