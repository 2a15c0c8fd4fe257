#pragma once

// Image files and encoded images: OpenCV's imgcodecs (every format it reads
// and writes) without linking it. imgcodecs brings in 140 shared libraries
// (GDAL, GDCM, OpenEXR, ...), a tenth of a second at every start of a
// program that links it, so it lives in a module (libdmask_opencv_codecs.so,
// codec/opencv_codecs_module.cc) loaded on the first call here: commands
// that never encode or decode an image never pay for it.
//
// The module is looked for beside the running program (../lib/dmask/, as
// installed) and then where the build put it; a missing module is an error
// of the call that needed it, naming where it was looked for.
//
// Thread safe (the module is loaded once; the calls share no state).

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>  // the cv::IMREAD_* and cv::IMWRITE_* flags only: not linked
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"

namespace dmask {

// `encoded` decoded as cv::imdecode does with `flags` (cv::IMREAD_*). An
// image it cannot decode is INVALID_ARGUMENT.
absl::StatusOr<cv::Mat> DecodeImageBytes(std::string_view encoded, int flags);

// `image` encoded as cv::imencode does for `extension` (".png", ".jpg", ...)
// with its `params` (JPEG quality, PNG compression).
absl::StatusOr<std::vector<uint8_t>> EncodeImageBytes(const std::string& extension,
                                                      const cv::Mat& image,
                                                      const std::vector<int>& params = {});

// Writes `image` in the format its extension names, with `params` as
// EncodeImageBytes has them; the file is replaced atomically. The error names
// the path.
absl::Status WriteImage(const std::string& path, const cv::Mat& image,
                        const std::vector<int>& params = {});

// Reads an image file with cv::imread semantics for `flags`; missing,
// unreadable or undecodable files are errors naming the path.
absl::StatusOr<cv::Mat> ReadImage(const std::string& path, int flags);

}  // namespace dmask
