#include "index/query_mask.h"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <tuple>

#include "renderer/dmask_renderer.h"
#include "renderer/mask.h"
#include "tests/support/test_support.h"

namespace dmask {
namespace {

cv::Mat1b Normalized(const cv::Mat& image, int size = 128) {
  QueryMaskOptions options;
  options.mask_size = size;
  auto packed = NormalizeMask(image, options);
  EXPECT_TRUE(packed.ok()) << packed.status();
  if (!packed.ok()) return cv::Mat1b();
  return UnpackMask(packed->data(), size);
}

TEST(QueryMaskTest, EmptyMaskIsRefused) {
  auto result = NormalizeMask(cv::Mat1b(50, 60, uint8_t{0}), QueryMaskOptions());
  ASSERT_FALSE(result.ok());
  EXPECT_NE(std::string(result.status().message()).find("empty"), std::string::npos);
  // Below the threshold counts as background.
  EXPECT_FALSE(NormalizeMask(cv::Mat1b(50, 60, uint8_t{127}), QueryMaskOptions()).ok());
}

TEST(QueryMaskTest, FullMaskIsCentredAndPaddedToASquare) {
  const cv::Mat1b mask = Normalized(cv::Mat1b(200, 300, uint8_t{255}));
  // 300 wide, 200 tall: a band of 128 * 2/3 rows in the middle.
  const cv::Rect box = cv::boundingRect(mask);
  EXPECT_EQ(box.width, 128);
  EXPECT_NEAR(box.height, 128.0 * 2 / 3, 1);
  EXPECT_NEAR(box.y + box.height / 2.0, 64, 0.5);
  EXPECT_EQ(cv::countNonZero(mask), box.area());
}

TEST(QueryMaskTest, OnePixelFillsTheMask) {
  cv::Mat1b image(40, 40, uint8_t{0});
  image(7, 30) = 255;
  EXPECT_EQ(cv::countNonZero(Normalized(image)), 128 * 128);
}

TEST(QueryMaskTest, PositionInTheImageDoesNotMatterEvenAtTheBorder) {
  cv::Mat1b shape(70, 45, uint8_t{0});
  cv::ellipse(shape, cv::Point(22, 35), cv::Size(20, 33), 15, 0, 360, 255, cv::FILLED);
  cv::Mat1b centred(300, 300, uint8_t{0});
  shape.copyTo(centred(cv::Rect(120, 100, 45, 70)));
  cv::Mat1b at_border(300, 300, uint8_t{0});
  shape.copyTo(at_border(cv::Rect(0, 230, 45, 70)));  // touches the left and bottom edges
  EXPECT_EQ(cv::countNonZero(Normalized(centred) != Normalized(at_border)), 0);
}

TEST(QueryMaskTest, TheImageBorderCutsTheSidesTheObjectTouches) {
  cv::Mat1b image(80, 100, uint8_t{0});
  image(cv::Rect(0, 50, 30, 30)) = 255;  // touches the left and bottom edges
  auto cut = CutByBorder(image, QueryMaskOptions());
  ASSERT_TRUE(cut.ok()) << cut.status();
  EXPECT_TRUE(cut->left && cut->bottom);
  EXPECT_FALSE(cut->right || cut->top);
  EXPECT_EQ(cut->width, 30);
  EXPECT_EQ(cut->height, 30);

  cv::Mat1b inside(80, 100, uint8_t{0});
  inside(cv::Rect(10, 10, 50, 40)) = 255;
  cut = CutByBorder(inside, QueryMaskOptions());
  ASSERT_TRUE(cut.ok());
  EXPECT_FALSE(cut->any());
  EXPECT_FALSE(CutByBorder(cv::Mat1b(8, 8, uint8_t{0}), QueryMaskOptions()).ok());
}

TEST(QueryMaskTest, GreyLevelsThresholdAt128AndColourIsConverted) {
  cv::Mat1b grey(20, 20, uint8_t{0});
  grey(cv::Rect(2, 2, 8, 8)) = 128;
  grey(cv::Rect(12, 12, 6, 6)) = 127;  // background
  cv::Mat3b colour;
  cv::cvtColor(grey, colour, cv::COLOR_GRAY2BGR);
  EXPECT_EQ(cv::countNonZero(Normalized(grey)), 128 * 128);  // only the 8x8 square
  EXPECT_EQ(cv::countNonZero(Normalized(colour) != Normalized(grey)), 0);
  EXPECT_FALSE(NormalizeMask(cv::Mat1f(4, 4, 1.0f), QueryMaskOptions()).ok());
}

TEST(QueryMaskTest, UpsamplingIsByExactArea) {
  // 2x1 pixels padded to a 2x2 square, to 4x4: rows 1..2 set exactly.
  cv::Mat1b image(1, 2, uint8_t{255});
  const cv::Mat1b mask = Normalized(image, 8);
  EXPECT_EQ(cv::countNonZero(mask.rowRange(2, 6)), 32);
  EXPECT_EQ(cv::countNonZero(mask.rowRange(0, 2)) + cv::countNonZero(mask.rowRange(6, 8)), 0);
}

// The spec's rule computed pixel by pixel: an output cell is set when the
// object covers at least half of it.
cv::Mat1b NormalizedByDefinition(const cv::Mat1b& image, int size) {
  const cv::Rect box = cv::boundingRect(image >= 128);
  const double side = std::max(box.width, box.height), step = side / size;
  const double x0 = box.x - (side - box.width) / 2, y0 = box.y - (side - box.height) / 2;
  auto overlap = [](double begin, double end, int pixel) {
    return std::max(0.0, std::min(end, pixel + 1.0) - std::max(begin, static_cast<double>(pixel)));
  };
  cv::Mat1b result(size, size, uint8_t{0});
  for (int j = 0; j < size; ++j) {
    for (int i = 0; i < size; ++i) {
      double covered = 0;
      for (int y = box.y; y < box.y + box.height; ++y) {
        for (int x = box.x; x < box.x + box.width; ++x) {
          if (image(y, x) < 128) continue;
          covered += overlap(x0 + i * step, x0 + (i + 1) * step, x) *
                     overlap(y0 + j * step, y0 + (j + 1) * step, y);
        }
      }
      result(j, i) = covered >= 0.5 * step * step * (1 - 1e-9) ? 255 : 0;
    }
  }
  return result;
}

TEST(QueryMaskTest, EveryCellFollowsTheHalfCoveredRule) {
  std::mt19937 random(3);
  // Down- and upsampled, wide and tall, boxes of odd and even sides.
  for (const auto& [rows, columns, size] : std::vector<std::tuple<int, int, int>>{
           {61, 47, 16}, {40, 90, 24}, {9, 5, 32}, {3, 7, 16}, {120, 33, 8}}) {
    cv::Mat1b image(rows, columns, uint8_t{0});
    for (int blob = 0; blob < 4; ++blob) {
      cv::ellipse(image, cv::Point(random() % columns, random() % rows),
                  cv::Size(1 + random() % columns / 2, 1 + random() % rows / 2), random() % 180, 0,
                  360, 100 + random() % 156, cv::FILLED);
    }
    const cv::Mat1b expected = NormalizedByDefinition(image, size);
    EXPECT_EQ(cv::countNonZero(Normalized(image, size) != expected), 0)
        << rows << "x" << columns << " to " << size;
  }
}

TEST(QueryMaskTest, HugeAndCorruptImagesAreRefusedWithoutDecoding) {
  // A PNG that claims 20000x20000: refused from its header.
  std::string png("\x89PNG\r\n\x1a\n\0\0\0\rIHDR", 16);
  const unsigned char size[8] = {0, 0, 0x4e, 0x20, 0, 0, 0x4e, 0x20};
  png.append(reinterpret_cast<const char*>(size), 8);
  png.append(100, '\0');
  auto huge = DecodeAndNormalizeMask(png, "huge.png", QueryMaskOptions());
  ASSERT_FALSE(huge.ok());
  EXPECT_EQ(huge.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_NE(std::string(huge.status().message()).find("20000x20000"), std::string::npos);
  // In memory, too.
  QueryMaskOptions small;
  small.max_pixels = 1000;
  EXPECT_EQ(NormalizeMask(cv::Mat1b(100, 100, uint8_t{255}), small).status().code(),
            absl::StatusCode::kResourceExhausted);

  std::vector<uint8_t> good;
  cv::imencode(".png", cv::Mat1b(30, 30, uint8_t{255}), good);
  std::string corrupt(good.begin(), good.end());
  corrupt.resize(corrupt.size() / 2);
  auto broken = DecodeAndNormalizeMask(corrupt, "broken.png", QueryMaskOptions());
  ASSERT_FALSE(broken.ok());
  EXPECT_NE(std::string(broken.status().message()).find("broken.png"), std::string::npos);
  EXPECT_FALSE(DecodeAndNormalizeMask("", "none.png", QueryMaskOptions()).ok());
  // Neither PNG nor any format dmask reads: refused before OpenCV, whose
  // DICOM reader aborted the process on this one (the fuzzer's finding).
  std::string unknown("\x89P", 2);
  unknown.append(200, '\0');
  auto refused = DecodeAndNormalizeMask(unknown, "unknown.png", QueryMaskOptions());
  ASSERT_FALSE(refused.ok());
  EXPECT_NE(std::string(refused.status().message()).find("unknown.png"), std::string::npos);
  // A PNG header claiming 4 G × 4 G pixels does not overflow the size check.
  std::string widest("\x89PNG\r\n\x1a\n\0\0\0\rIHDR\xff\xff\xff\xff\xff\xff\xff\xff", 24);
  widest.append(100, '\0');
  EXPECT_EQ(DecodeAndNormalizeMask(widest, "widest.png", QueryMaskOptions()).status().code(),
            absl::StatusCode::kResourceExhausted);
  // The other formats still decode.
  for (const char* extension : {".bmp", ".jpg", ".tiff", ".pgm", ".webp"}) {
    std::vector<uint8_t> other;
    ASSERT_TRUE(cv::imencode(extension, cv::Mat1b(30, 30, uint8_t{255}), other)) << extension;
    EXPECT_TRUE(DecodeAndNormalizeMask(std::string(other.begin(), other.end()),
                                       std::string("good") + extension, QueryMaskOptions())
                    .ok())
        << extension;
  }
  EXPECT_TRUE(
      DecodeAndNormalizeMask(std::string(good.begin(), good.end()), "good.png", QueryMaskOptions())
          .ok());
}

TEST(QueryMaskTest, AnUncroppedRenderNormalizesToTheDMaskOfTheSameView) {
  // The two halves of the spec agree: normalizing a big uncropped silhouette
  // gives the D-mask the renderer makes directly.
  TriangleMesh chair = testing::MakeSymmetricChair();
  ApplyNormalization(ComputeNormalization(chair), &chair);
  auto caster = RayCaster::Create(chair);
  ASSERT_TRUE(caster.ok());
  const DMaskOptions options;
  for (const auto& [azimuth, elevation] :
       std::vector<std::pair<double, double>>{{30, 20}, {200, 50}, {0, 10}}) {
    auto images = (*caster)->Render(CameraFrame::Spec(azimuth, elevation, options.distance),
                                    Intrinsics::FromVerticalFov(60, 2048, 2048), false);
    ASSERT_TRUE(images.ok());
    const cv::Mat1b from_image = Normalized(images->silhouette);
    DMaskRenderer renderer(options);
    std::vector<uint8_t> packed(options.mask_bytes());
    renderer.RenderView(**caster, chair, azimuth, elevation, packed.data());
    const cv::Mat1b direct = UnpackMask(packed.data(), options.mask_size);
    // The big render's box is off by up to one of its pixels (a sixth of a
    // mask pixel here), so half-covered border pixels may flip; nothing else.
    cv::Mat1b dilated, eroded;
    cv::dilate(direct, dilated, cv::Mat());
    cv::erode(direct, eroded, cv::Mat());
    const cv::Mat1b border = dilated != eroded;
    const cv::Mat1b differing = from_image != direct;
    EXPECT_EQ(cv::countNonZero(differing & ~border), 0) << azimuth << ", " << elevation;
    EXPECT_LE(cv::countNonZero(differing), cv::countNonZero(border) / 10)
        << azimuth << ", " << elevation;
  }
}

}  // namespace
}  // namespace dmask
