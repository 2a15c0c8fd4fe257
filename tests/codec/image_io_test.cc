// Images through the codec module (codec/image_io.h), loaded on first use.

#include "codec/image_io.h"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

#include "tests/support/test_support.h"
#include "util/file.h"

namespace dmask {
namespace {

using testing::TempDir;

cv::Mat1b Gradient() {
  cv::Mat1b image(24, 40);
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) image(y, x) = static_cast<uint8_t>(6 * x + y);
  }
  return image;
}

TEST(ImageIoTest, EncodesAndDecodesAsOpenCvDoes) {
  const cv::Mat1b image = Gradient();
  auto png = EncodeImageBytes(".png", image);
  ASSERT_TRUE(png.ok()) << png.status();
  auto decoded =
      DecodeImageBytes(std::string_view(reinterpret_cast<const char*>(png->data()), png->size()),
                       cv::IMREAD_UNCHANGED);
  ASSERT_TRUE(decoded.ok()) << decoded.status();
  EXPECT_EQ(cv::norm(*decoded, image, cv::NORM_INF), 0);

  // JPEG is lossy: the module's answer must be OpenCV's own, byte for byte.
  std::vector<uint8_t> reference;
  ASSERT_TRUE(cv::imencode(".jpg", image, reference, {cv::IMWRITE_JPEG_QUALITY, 80}));
  auto jpeg = EncodeImageBytes(".jpg", image, {cv::IMWRITE_JPEG_QUALITY, 80});
  ASSERT_TRUE(jpeg.ok()) << jpeg.status();
  EXPECT_EQ(*jpeg, reference);
  auto colour =
      DecodeImageBytes(std::string_view(reinterpret_cast<const char*>(jpeg->data()), jpeg->size()),
                       cv::IMREAD_COLOR);
  ASSERT_TRUE(colour.ok()) << colour.status();
  EXPECT_EQ(cv::norm(*colour, cv::imdecode(reference, cv::IMREAD_COLOR), cv::NORM_INF), 0);
}

TEST(ImageIoTest, WritesAndReadsFilesAndNamesThemInErrors) {
  TempDir dir;
  const std::string path = dir / "gradient.png";
  ASSERT_TRUE(WriteImage(path, Gradient()).ok());
  auto read = ReadImage(path, cv::IMREAD_GRAYSCALE);
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(cv::norm(*read, Gradient(), cv::NORM_INF), 0);

  const absl::Status unknown = WriteImage(dir / "gradient.unknown", Gradient());
  EXPECT_FALSE(unknown.ok());
  EXPECT_NE(unknown.message().find("gradient.unknown"), std::string::npos) << unknown;
  EXPECT_FALSE(FileExists(dir / "gradient.unknown"));

  ASSERT_TRUE(WriteFileAtomically(dir / "garbage.png", "not an image").ok());
  auto garbage = ReadImage(dir / "garbage.png", cv::IMREAD_UNCHANGED);
  EXPECT_EQ(garbage.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(garbage.status().message().find("garbage.png"), std::string::npos);
  EXPECT_FALSE(ReadImage(dir / "missing.png", cv::IMREAD_UNCHANGED).ok());
  EXPECT_FALSE(DecodeImageBytes("", cv::IMREAD_UNCHANGED).ok());
}

}  // namespace
}  // namespace dmask
