// libdmask_opencv_codecs.so: cv::imdecode and cv::imencode behind
// codec/codec_module.h, so that only this module links OpenCV's imgcodecs.

#include <opencv2/imgcodecs.hpp>

#include "codec/codec_module.h"

namespace dmask {
namespace {

bool Decode(const uint8_t* data, size_t size, int flags, cv::Mat* image, std::string* error) {
  try {
    *image =
        cv::imdecode(cv::Mat(1, static_cast<int>(size), CV_8U, const_cast<uint8_t*>(data)), flags);
  } catch (const cv::Exception& exception) {
    *error = exception.what();
    return false;
  }
  if (image->empty()) *error = "not an image OpenCV reads, or damaged";
  return !image->empty();
}

bool Encode(const std::string& extension, const cv::Mat& image, const std::vector<int>& params,
            std::vector<uint8_t>* encoded, std::string* error) {
  try {
    if (cv::imencode(extension, image, *encoded, params)) return true;
  } catch (const cv::Exception& exception) {
    *error = exception.what();
    return false;
  }
  *error = "OpenCV cannot encode it";
  return false;
}

constexpr CodecModule kModule = {Decode, Encode};

}  // namespace
}  // namespace dmask

extern "C" __attribute__((visibility("default"))) const dmask::CodecModule* DmaskCodecModule() {
  return &dmask::kModule;
}
