#pragma once

// The interface between codec/image_io.cc and the module it loads
// (codec/opencv_codecs_module.cc). Internal to codec/: both sides are built
// together, with the same compiler and OpenCV, so C++ types may cross.

#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace dmask {

struct CodecModule {
  // false, with `error` set, when cv::imdecode returns nothing or throws.
  bool (*decode)(const uint8_t* data, size_t size, int flags, cv::Mat* image, std::string* error);
  // false, with `error` set, when cv::imencode refuses or throws.
  bool (*encode)(const std::string& extension, const cv::Mat& image, const std::vector<int>& params,
                 std::vector<uint8_t>* encoded, std::string* error);
};

}  // namespace dmask

// The module's one exported symbol.
#define DMASK_CODEC_MODULE_SYMBOL "DmaskCodecModule"
extern "C" const dmask::CodecModule* DmaskCodecModule();
