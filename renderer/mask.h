#pragma once

// Bit-packed square masks: S×S bits, row-major, most significant bit first,
// ceil(S²/8) bytes. This is the layout of the cache and of the wire.

#include <cstddef>
#include <cstdint>
#include <opencv2/core.hpp>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"

namespace dmask {

// The sides a D-mask may have, in pixels: the one range every module checks
// (renders, caches, queries, refinement).
constexpr int kMinMaskSize = 8;
constexpr int kMaxMaskSize = 1024;

// OK when `size` is in kMinMaskSize..kMaxMaskSize; otherwise an
// InvalidArgument error that names `what` ("mask size must be in 8..1024,
// got 4").
absl::Status CheckMaskSize(int size, absl::string_view what);

constexpr size_t PackedMaskBytes(int size) {
  return (static_cast<size_t>(size) * static_cast<size_t>(size) + 7) / 8;
}

inline bool MaskBit(const uint8_t* packed, int size, int row, int column) {
  const size_t bit =
      static_cast<size_t>(row) * static_cast<size_t>(size) + static_cast<size_t>(column);
  return (packed[bit >> 3] >> (7 - (bit & 7))) & 1;
}

// |A ∩ B| / |A ∪ B| of two packed masks of `bytes` bytes each; 1 when both
// are empty (they are the same mask).
double PackedMaskIou(const uint8_t* a, const uint8_t* b, size_t bytes);

// 0/255 image of a packed mask.
cv::Mat1b UnpackMask(const uint8_t* packed, int size);
// Packs a square image (nonzero = set) into `packed` (PackedMaskBytes bytes).
void PackMask(const cv::Mat1b& image, uint8_t* packed);

}  // namespace dmask
