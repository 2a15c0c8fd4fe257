#include "renderer/mask.h"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <random>
#include <vector>

#include "tests/support/test_support.h"

namespace dmask {
namespace {

using testing::Pack;

// Sizes whose packed bytes are whole 64-bit words (64) and are not (12: 18
// bytes; 100: 1,250), against counts on the unpacked images.
TEST(PackedMaskTest, IouIsIntersectionOverUnionOfTheSetPixels) {
  std::mt19937 random(7);
  for (const int size : {12, 64, 100}) {
    cv::Mat1b a(size, size), b(size, size);
    for (int i = 0; i < size * size; ++i) {
      a(i / size, i % size) = random() % 3 == 0 ? 255 : 0;
      b(i / size, i % size) = random() % 2 == 0 ? 255 : 0;
    }
    const double expected =
        static_cast<double>(cv::countNonZero(a & b)) / static_cast<double>(cv::countNonZero(a | b));
    const std::vector<uint8_t> pa = Pack(a), pb = Pack(b);
    EXPECT_DOUBLE_EQ(PackedMaskIou(pa.data(), pb.data(), pa.size()), expected) << size;
    EXPECT_DOUBLE_EQ(PackedMaskIou(pa.data(), pa.data(), pa.size()), 1.0) << size;
  }
  const std::vector<uint8_t> empty(PackedMaskBytes(12), 0), full(PackedMaskBytes(12), 0xff);
  EXPECT_EQ(PackedMaskIou(empty.data(), empty.data(), empty.size()), 1.0);  // the same mask
  EXPECT_EQ(PackedMaskIou(empty.data(), full.data(), empty.size()), 0.0);
}

}  // namespace
}  // namespace dmask
