// libFuzzer target: decode an arbitrary file as a query mask (the fast grey
// PNG decoder, or OpenCV's for anything else) and normalize it.

#include <cstddef>
#include <cstdint>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "index/query_mask.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  dmask::QueryMaskOptions options;
  options.mask_size = 32;
  options.max_pixels = 4'000'000;  // within the fuzzer's memory limit
  const std::string encoded(reinterpret_cast<const char*>(data), size);
  auto image = dmask::DecodeImage(encoded, "fuzz.png", options, cv::IMREAD_UNCHANGED);
  if (!image.ok()) return 0;
  (void)dmask::NormalizeMask(*image, options);
  (void)dmask::CutByBorder(*image, options);
  return 0;
}
