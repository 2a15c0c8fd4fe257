#include "index/grey_png.h"

#include <libdeflate.h>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

namespace dmask {
namespace {

uint32_t BigEndian(const unsigned char* bytes) {
  return (uint32_t{bytes[0]} << 24) | (uint32_t{bytes[1]} << 16) | (uint32_t{bytes[2]} << 8) |
         uint32_t{bytes[3]};
}

bool IsType(const unsigned char* type, const char* name) { return std::memcmp(type, name, 4) == 0; }

// Chunks that do not change the pixels cv::imdecode returns.
bool IsHarmless(const unsigned char* type) {
  for (const char* name : {"tEXt", "zTXt", "iTXt", "tIME", "pHYs"}) {
    if (IsType(type, name)) return true;
  }
  return false;
}

int Paeth(int left, int up, int up_left) {
  const int estimate = left + up - up_left;
  const int to_left = std::abs(estimate - left), to_up = std::abs(estimate - up),
            to_up_left = std::abs(estimate - up_left);
  if (to_left <= to_up && to_left <= to_up_left) return left;
  return to_up <= to_up_left ? up : up_left;
}

constexpr uint64_t kEightOnes = 0x0101010101010101ULL;

uint64_t Load8(const uint8_t* bytes) {
  uint64_t word = 0;
  std::memcpy(&word, bytes, 8);
  return word;
}

// The bytewise sums (mod 256) of two words.
uint64_t AddBytes(uint64_t a, uint64_t b) {
  constexpr uint64_t kLowSeven = 0x7f7f7f7f7f7f7f7fULL;
  return ((a & kLowSeven) + (b & kLowSeven)) ^ ((a ^ b) & ~kLowSeven);
}

// Undoes one row's filter (one byte per pixel): `filtered` holds the row's
// bytes as stored, `previous` the row above, decoded (zeros above the first
// row); the decoded row goes to `row`. Mask rows are long runs: where eight
// filtered bytes are zero and the predictor is constant over them, the
// eight pixels are set at once.
bool Unfilter(int filter, const uint8_t* __restrict filtered, const uint8_t* __restrict previous,
              uint8_t* __restrict row, size_t width) {
  switch (filter) {
    case 0:
      std::memcpy(row, filtered, width);
      return true;
    case 1: {
      row[0] = filtered[0];
      size_t x = 1;
      while (x < width) {
        if (x + 8 <= width && Load8(filtered + x) == 0) {
          std::memset(row + x, row[x - 1], 8);
          x += 8;
          continue;
        }
        row[x] = static_cast<uint8_t>(filtered[x] + row[x - 1]);
        ++x;
      }
      return true;
    }
    case 2: {
      size_t x = 0;
      for (; x + 8 <= width; x += 8) {
        const uint64_t sum = AddBytes(Load8(filtered + x), Load8(previous + x));
        std::memcpy(row + x, &sum, 8);
      }
      for (; x < width; ++x) row[x] = static_cast<uint8_t>(filtered[x] + previous[x]);
      return true;
    }
    case 3:
      row[0] = static_cast<uint8_t>(filtered[0] + (previous[0] >> 1));
      for (size_t x = 1; x < width; ++x) {
        row[x] = static_cast<uint8_t>(filtered[x] + ((row[x - 1] + previous[x]) >> 1));
      }
      return true;
    case 4: {
      row[0] = static_cast<uint8_t>(filtered[0] + previous[0]);
      size_t x = 1;
      while (x < width) {
        // Left, up and up-left all equal: the predictor is that value.
        const uint8_t left = row[x - 1];
        if (x + 8 <= width && Load8(filtered + x) == 0 && previous[x - 1] == left &&
            Load8(previous + x) == kEightOnes * left) {
          std::memset(row + x, left, 8);
          x += 8;
          continue;
        }
        row[x] = static_cast<uint8_t>(filtered[x] + Paeth(left, previous[x], previous[x - 1]));
        ++x;
      }
      return true;
    }
    default:
      return false;
  }
}

struct DecompressorDeleter {
  void operator()(libdeflate_decompressor* decompressor) const {
    libdeflate_free_decompressor(decompressor);
  }
};

}  // namespace

bool IsPng(std::string_view encoded) {
  static constexpr std::string_view kSignature("\x89PNG\r\n\x1a\n", 8);
  return encoded.substr(0, kSignature.size()) == kSignature;
}

bool PngSize(std::string_view encoded, uint32_t* width, uint32_t* height) {
  // The signature, then IHDR's length and type; width and height follow.
  if (encoded.size() < 24 || !IsPng(encoded)) return false;
  const auto* bytes = reinterpret_cast<const unsigned char*>(encoded.data());
  *width = BigEndian(bytes + 16);
  *height = BigEndian(bytes + 20);
  return true;
}

std::optional<cv::Mat1b> DecodePlainGreyPng(std::string_view encoded, int64_t max_pixels) {
  const auto* bytes = reinterpret_cast<const unsigned char*>(encoded.data());
  const size_t size = encoded.size();
  // IHDR: length 13, type, width, height, depth, colour type, compression,
  // filter method, interlace, CRC.
  uint32_t width = 0, height = 0;
  if (size < 33 || !PngSize(encoded, &width, &height) || BigEndian(bytes + 8) != 13 ||
      !IsType(bytes + 12, "IHDR")) {
    return std::nullopt;
  }
  if (width == 0 || height == 0 || uint64_t{width} * height > static_cast<uint64_t>(max_pixels) ||
      bytes[24] != 8 || bytes[25] != 0 || bytes[26] != 0 || bytes[27] != 0 || bytes[28] != 0) {
    return std::nullopt;
  }
  std::string compressed;
  bool ended = false;
  for (size_t at = 8; !ended;) {
    if (size - at < 12) return std::nullopt;
    const uint32_t length = BigEndian(bytes + at);
    if (length > size - at - 12) return std::nullopt;
    const unsigned char* type = bytes + at + 4;
    const unsigned char* data = type + 4;
    if (libdeflate_crc32(0, type, length + 4) != BigEndian(data + length)) return std::nullopt;
    if (IsType(type, "IDAT")) {
      compressed.append(reinterpret_cast<const char*>(data), length);
    } else if (IsType(type, "IEND")) {
      ended = true;
    } else if (!(at == 8 && IsType(type, "IHDR")) && !IsHarmless(type)) {
      return std::nullopt;
    }
    at += 12 + size_t{length};
  }

  // Each row: its filter byte, then one byte per pixel.
  const size_t stride = size_t{width} + 1;
  std::vector<uint8_t> raw(stride * height);
  // Exactly the rows, and nothing after the zlib stream (libpng warns).
  size_t consumed = 0;
  const std::unique_ptr<libdeflate_decompressor, DecompressorDeleter> decompressor(
      libdeflate_alloc_decompressor());
  if (!decompressor ||
      libdeflate_zlib_decompress_ex(decompressor.get(), compressed.data(), compressed.size(),
                                    raw.data(), raw.size(), &consumed,
                                    nullptr) != LIBDEFLATE_SUCCESS ||
      consumed != compressed.size()) {
    return std::nullopt;
  }
  cv::Mat1b image(static_cast<int>(height), static_cast<int>(width));
  const std::vector<uint8_t> zeros(width, 0);
  for (uint32_t y = 0; y < height; ++y) {
    const uint8_t* previous = y == 0 ? zeros.data() : image.ptr<uint8_t>(static_cast<int>(y) - 1);
    if (!Unfilter(raw[y * stride], &raw[y * stride + 1], previous,
                  image.ptr<uint8_t>(static_cast<int>(y)), width)) {
      return std::nullopt;
    }
  }
  return image;
}

}  // namespace dmask
