#pragma once

// PNG headers, and a fast decoder for the PNGs object masks nearly always are: 8-bit grey,
// not interlaced, nothing but IHDR, IDAT, IEND and text or time chunks
// (all of Pix3D's 10,069 masks). libpng through OpenCV inflates such a file,
// whose rows are long runs, one byte at a time; this decoder inflates it with
// libdeflate, five times faster on a 1-megapixel mask (bench/RESULTS.md).
// Any other PNG, and any file it finds unusual or damaged, is left to
// cv::imdecode, whose answer is the reference: callers fall back to it.
//
// Thread safe (no shared state).

#include <cstdint>
#include <opencv2/core.hpp>
#include <optional>
#include <string_view>

namespace dmask {

// Whether `encoded` starts with the PNG signature.
bool IsPng(std::string_view encoded);

// A PNG's size as its IHDR chunk gives it, read without decoding, so that a
// huge image is refused before anything is allocated; false when `encoded`
// is not a PNG or too short to hold one.
bool PngSize(std::string_view encoded, uint32_t* width, uint32_t* height);

// The grey image of `encoded` when it is such a PNG, intact (each chunk's
// CRC, the zlib stream's checksum and its exact length checked) and of at
// most `max_pixels` pixels; otherwise nullopt.
std::optional<cv::Mat1b> DecodePlainGreyPng(std::string_view encoded, int64_t max_pixels);

}  // namespace dmask
