#pragma once

// Image files: writing any format OpenCV encodes (by extension), and reading
// with a pixel limit checked from the header before anything is decoded.

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace dmask {

// Writes `image`; `params` are cv::imwrite's (JPEG quality, PNG compression).
// The error names the path.
absl::Status WriteImage(const std::string& path, const cv::Mat& image,
                        const std::vector<int>& params = {});

// Reads an image file with cv::IMREAD_UNCHANGED semantics for `flags`;
// missing, unreadable or undecodable files are errors naming the path.
absl::StatusOr<cv::Mat> ReadImage(const std::string& path, int flags);

}  // namespace dmask
