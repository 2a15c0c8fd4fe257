#include "index/grey_png.h"

#include <gtest/gtest.h>
#include <libdeflate.h>

#include <cstdint>
#include <cstring>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <string>
#include <vector>

namespace dmask {
namespace {

constexpr int64_t kNoLimit = int64_t{1} << 40;

void AppendBigEndian(uint32_t value, std::string* out) {
  for (int shift = 24; shift >= 0; shift -= 8) out->push_back(static_cast<char>(value >> shift));
}

void AppendChunk(const char* type, const std::string& data, std::string* png) {
  AppendBigEndian(static_cast<uint32_t>(data.size()), png);
  const std::string typed = std::string(type, 4) + data;
  png->append(typed);
  AppendBigEndian(libdeflate_crc32(0, typed.data(), typed.size()), png);
}

int Paeth(int left, int up, int up_left) {
  const int estimate = left + up - up_left;
  const int a = std::abs(estimate - left), b = std::abs(estimate - up),
            c = std::abs(estimate - up_left);
  if (a <= b && a <= c) return left;
  return b <= c ? up : up_left;
}

// A PNG of `image` (8-bit grey) written here, not by libpng, so that every
// row filter is used: row y gets filter `filters[y % filters.size()]`.
// `extra` chunks go before IDAT; `bit_depth`, `colour_type` and `interlace`
// only change the header (for files this decoder must leave to OpenCV).
struct PngWriter {
  std::vector<int> filters = {0, 1, 2, 3, 4};
  std::vector<std::pair<std::string, std::string>> extra;
  int bit_depth = 8, colour_type = 0, interlace = 0;
  std::string after_stream;  // bytes after the zlib stream, inside IDAT

  std::string Write(const cv::Mat1b& image) const {
    std::string rows;
    for (int y = 0; y < image.rows; ++y) {
      const int filter = filters[static_cast<size_t>(y) % filters.size()];
      rows.push_back(static_cast<char>(filter));
      for (int x = 0; x < image.cols; ++x) {
        const int value = image(y, x);
        const int left = x > 0 ? image(y, x - 1) : 0;
        const int up = y > 0 ? image(y - 1, x) : 0;
        const int up_left = x > 0 && y > 0 ? image(y - 1, x - 1) : 0;
        const int predictor = filter == 0   ? 0
                              : filter == 1 ? left
                              : filter == 2 ? up
                              : filter == 3 ? (left + up) / 2
                                            : Paeth(left, up, up_left);
        rows.push_back(static_cast<char>((value - predictor) & 0xff));
      }
    }
    libdeflate_compressor* compressor = libdeflate_alloc_compressor(6);
    std::string compressed(libdeflate_zlib_compress_bound(compressor, rows.size()), '\0');
    compressed.resize(libdeflate_zlib_compress(compressor, rows.data(), rows.size(),
                                               compressed.data(), compressed.size()));
    libdeflate_free_compressor(compressor);
    compressed += after_stream;

    std::string png("\x89PNG\r\n\x1a\n", 8);
    std::string header;
    AppendBigEndian(static_cast<uint32_t>(image.cols), &header);
    AppendBigEndian(static_cast<uint32_t>(image.rows), &header);
    header += {static_cast<char>(bit_depth), static_cast<char>(colour_type), 0, 0,
               static_cast<char>(interlace)};
    AppendChunk("IHDR", header, &png);
    for (const auto& [type, data] : extra) AppendChunk(type.c_str(), data, &png);
    // Two IDAT chunks: the stream may be split anywhere.
    const size_t half = compressed.size() / 2;
    AppendChunk("IDAT", compressed.substr(0, half), &png);
    AppendChunk("IDAT", compressed.substr(half), &png);
    AppendChunk("IEND", "", &png);
    return png;
  }
};

// Random grey levels, and a mask-like image: runs of 0 and 255 with a few
// grey edge pixels, wide enough for the eight-pixel shortcuts.
std::vector<cv::Mat1b> TestImages() {
  std::mt19937 random(7);
  cv::Mat1b noise(37, 53);
  for (auto& pixel : noise) pixel = static_cast<uint8_t>(random() & 0xff);
  cv::Mat1b mask(90, 131, uint8_t{0});
  cv::ellipse(mask, cv::Point(70, 40), cv::Size(50, 30), 20, 0, 360, 255, cv::FILLED, cv::LINE_AA);
  cv::rectangle(mask, cv::Rect(5, 60, 40, 25), 255, cv::FILLED);
  return {noise, mask, cv::Mat1b(1, 1, uint8_t{200}), cv::Mat1b(5, 3, uint8_t{255})};
}

bool Equal(const cv::Mat1b& a, const cv::Mat1b& b) {
  return a.size() == b.size() && cv::countNonZero(a != b) == 0;
}

cv::Mat1b Reference(const std::string& png) {
  return cv::imdecode(
      cv::Mat(1, static_cast<int>(png.size()), CV_8U, const_cast<char*>(png.data())),
      cv::IMREAD_UNCHANGED);
}

TEST(GreyPngTest, EveryRowFilterDecodesAsLibpngDoes) {
  for (const cv::Mat1b& image : TestImages()) {
    for (const std::vector<int>& filters :
         std::vector<std::vector<int>>{{0}, {1}, {2}, {3}, {4}, {0, 1, 2, 3, 4}, {4, 2, 1}}) {
      PngWriter writer;
      writer.filters = filters;
      const std::string png = writer.Write(image);
      ASSERT_TRUE(Equal(Reference(png), image)) << "the test's writer is wrong";
      const std::optional<cv::Mat1b> decoded = DecodePlainGreyPng(png, kNoLimit);
      ASSERT_TRUE(decoded.has_value()) << image.size() << " filter " << filters[0];
      EXPECT_TRUE(Equal(*decoded, image)) << image.size() << " filter " << filters[0];
    }
  }
}

TEST(GreyPngTest, PngsWrittenByOpenCvDecodeTheSame) {
  for (const cv::Mat1b& image : TestImages()) {
    std::vector<uint8_t> encoded;
    ASSERT_TRUE(cv::imencode(".png", image, encoded));
    const std::optional<cv::Mat1b> decoded =
        DecodePlainGreyPng(std::string(encoded.begin(), encoded.end()), kNoLimit);
    ASSERT_TRUE(decoded.has_value());
    EXPECT_TRUE(Equal(*decoded, image));
  }
}

TEST(GreyPngTest, TextChunksAreSkipped) {
  PngWriter writer;
  writer.extra = {{"tEXt", std::string("Comment\0a mask", 14)}, {"pHYs", std::string(9, '\1')}};
  const cv::Mat1b image = TestImages()[1];
  const std::optional<cv::Mat1b> decoded = DecodePlainGreyPng(writer.Write(image), kNoLimit);
  ASSERT_TRUE(decoded.has_value());
  EXPECT_TRUE(Equal(*decoded, image));
}

TEST(GreyPngTest, OtherKindsOfPngAreLeftToOpenCv) {
  const cv::Mat1b image = TestImages()[1];
  auto declined = [&](const PngWriter& writer) {
    return !DecodePlainGreyPng(writer.Write(image), kNoLimit).has_value();
  };
  PngWriter rgb;
  rgb.colour_type = 2;
  EXPECT_TRUE(declined(rgb));
  PngWriter sixteen_bits;
  sixteen_bits.bit_depth = 16;
  EXPECT_TRUE(declined(sixteen_bits));
  PngWriter interlaced;
  interlaced.interlace = 1;
  EXPECT_TRUE(declined(interlaced));
  // Transparency and gamma may change what OpenCV returns.
  PngWriter transparent;
  transparent.extra = {{"tRNS", std::string("\0\0", 2)}};
  EXPECT_TRUE(declined(transparent));
  PngWriter gamma;
  gamma.extra = {{"gAMA", std::string("\0\0\xb1\x8f", 4)}};
  EXPECT_TRUE(declined(gamma));
  // More pixels than allowed.
  EXPECT_FALSE(DecodePlainGreyPng(PngWriter().Write(image), image.total() - 1).has_value());
  EXPECT_TRUE(DecodePlainGreyPng(PngWriter().Write(image), image.total()).has_value());
}

TEST(GreyPngTest, DamagedFilesAreLeftToOpenCv) {
  const cv::Mat1b image = TestImages()[1];
  const std::string good = PngWriter().Write(image);
  ASSERT_TRUE(DecodePlainGreyPng(good, kNoLimit).has_value());
  // Every truncation.
  for (size_t size = 0; size < good.size(); size += 7) {
    EXPECT_FALSE(DecodePlainGreyPng(good.substr(0, size), kNoLimit).has_value()) << size;
  }
  // A flipped bit anywhere after the signature: a CRC, a length or the
  // stream no longer checks out.
  for (size_t at = 8; at < good.size(); at += 5) {
    std::string flipped = good;
    flipped[at] = static_cast<char>(flipped[at] ^ 0x10);
    EXPECT_FALSE(DecodePlainGreyPng(flipped, kNoLimit).has_value()) << at;
  }
  // A bad filter type, with the stream and CRCs intact.
  PngWriter bad_filter;
  bad_filter.filters = {5};
  EXPECT_FALSE(DecodePlainGreyPng(bad_filter.Write(image), kNoLimit).has_value());
  // Bytes after the zlib stream.
  PngWriter trailing;
  trailing.after_stream = "xyz";
  EXPECT_FALSE(DecodePlainGreyPng(trailing.Write(image), kNoLimit).has_value());
  // Too few rows for the header's size.
  std::string short_image = PngWriter().Write(image.rowRange(0, 10).clone());
  std::string header;
  AppendBigEndian(static_cast<uint32_t>(image.cols), &header);
  AppendBigEndian(static_cast<uint32_t>(image.rows), &header);
  header += {8, 0, 0, 0, 0};
  std::string png("\x89PNG\r\n\x1a\n", 8);
  AppendChunk("IHDR", header, &png);
  png += short_image.substr(33);
  EXPECT_FALSE(DecodePlainGreyPng(png, kNoLimit).has_value());
}

}  // namespace
}  // namespace dmask
