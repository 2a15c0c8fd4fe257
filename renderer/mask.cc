#include "renderer/mask.h"

#include <cstring>

namespace dmask {

cv::Mat1b UnpackMask(const uint8_t* packed, int size) {
  cv::Mat1b image(size, size);
  for (int row = 0; row < size; ++row) {
    for (int column = 0; column < size; ++column) {
      image(row, column) = MaskBit(packed, size, row, column) ? 255 : 0;
    }
  }
  return image;
}

void PackMask(const cv::Mat1b& image, uint8_t* packed) {
  const int size = image.rows;
  std::memset(packed, 0, PackedMaskBytes(size));
  for (int row = 0; row < size; ++row) {
    for (int column = 0; column < size; ++column) {
      if (image(row, column) == 0) continue;
      const size_t bit =
          static_cast<size_t>(row) * static_cast<size_t>(size) + static_cast<size_t>(column);
      packed[bit >> 3] |= static_cast<uint8_t>(0x80u >> (bit & 7));
    }
  }
}

}  // namespace dmask
