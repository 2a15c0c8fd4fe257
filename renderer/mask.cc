#include "renderer/mask.h"

#include <cstring>

#include "absl/strings/str_cat.h"

namespace dmask {

absl::Status CheckMaskSize(int size, absl::string_view what) {
  if (size < kMinMaskSize || size > kMaxMaskSize) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, " must be in ", kMinMaskSize, "..", kMaxMaskSize, ", got ", size));
  }
  return absl::OkStatus();
}

namespace {

// The body of PackedMaskIou, compiled with and without hardware popcount
// (the build targets baseline x86-64, where each popcount is a library call).
inline __attribute__((always_inline)) double PackedMaskIouBody(const uint8_t* a, const uint8_t* b,
                                                               size_t bytes) {
  int64_t both = 0, either = 0;
  size_t i = 0;
  for (; i + 8 <= bytes; i += 8) {
    uint64_t x = 0, y = 0;
    std::memcpy(&x, a + i, 8);
    std::memcpy(&y, b + i, 8);
    both += __builtin_popcountll(x & y);
    either += __builtin_popcountll(x | y);
  }
  for (; i < bytes; ++i) {
    both += __builtin_popcount(a[i] & b[i]);
    either += __builtin_popcount(a[i] | b[i]);
  }
  return either > 0 ? static_cast<double>(both) / static_cast<double>(either) : 1.0;
}

__attribute__((target("popcnt"))) double PackedMaskIouPopcnt(const uint8_t* a, const uint8_t* b,
                                                             size_t bytes) {
  return PackedMaskIouBody(a, b, bytes);
}

double PackedMaskIouPortable(const uint8_t* a, const uint8_t* b, size_t bytes) {
  return PackedMaskIouBody(a, b, bytes);
}

using PackedMaskIouFunction = double (*)(const uint8_t*, const uint8_t*, size_t);

PackedMaskIouFunction PickPackedMaskIou() {
  __builtin_cpu_init();
  return __builtin_cpu_supports("popcnt") ? PackedMaskIouPopcnt : PackedMaskIouPortable;
}

}  // namespace

double PackedMaskIou(const uint8_t* a, const uint8_t* b, size_t bytes) {
  static const PackedMaskIouFunction iou = PickPackedMaskIou();
  return iou(a, b, bytes);
}

cv::Mat1b UnpackMask(const uint8_t* packed, int size) {
  cv::Mat1b image(size, size);
  // The image is continuous and bits run row-major, so unpack byte by byte.
  uint8_t* pixels = image.ptr<uint8_t>(0);
  const size_t count = static_cast<size_t>(size) * static_cast<size_t>(size);
  const size_t whole_bytes = count / 8;
  for (size_t byte = 0; byte < whole_bytes; ++byte) {
    const uint8_t bits = packed[byte];
    uint8_t* out = pixels + byte * 8;
    for (int bit = 0; bit < 8; ++bit) out[bit] = ((bits >> (7 - bit)) & 1) ? 255 : 0;
  }
  for (size_t i = whole_bytes * 8; i < count; ++i) {
    pixels[i] = ((packed[i >> 3] >> (7 - (i & 7))) & 1) ? 255 : 0;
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
