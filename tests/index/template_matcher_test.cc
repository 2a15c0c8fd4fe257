#include "index/template_matcher.h"

#include <gtest/gtest.h>

#include <opencv2/imgproc.hpp>
#include <random>

#include "renderer/mask.h"
#include "tests/support/test_support.h"

namespace dmask {
namespace {

using testing::Pack;

// The documented reduction, done independently with OpenCV: area
// resampling, a pixel set when at least half of it is covered.
cv::Mat1f Reduce(const cv::Mat1b& mask, int side) {
  cv::Mat1d full, reduced;
  mask.convertTo(full, CV_64F, 1.0 / 255);
  cv::resize(full, reduced, cv::Size(side, side), 0, 0, cv::INTER_AREA);
  cv::Mat1f bits;
  cv::Mat1b(reduced >= 0.5 - 1e-9).convertTo(bits, CV_32F, 1.0 / 255);
  return bits;
}

// The paper's score with OpenCV: matchTemplate at every scale, best of all.
float OpenCvScore(const cv::Mat1b& query, const cv::Mat1b& gallery, const TemplateMatchOptions& o) {
  const cv::Mat1f gallery_bits = Reduce(gallery, o.match_size);
  float best = 0;
  for (const double scale : o.scales) {
    const int n = static_cast<int>(std::lround(scale * o.match_size));
    const cv::Mat1f query_bits = Reduce(query, n);
    const bool query_slides = n <= o.match_size;
    cv::Mat1f result;
    cv::matchTemplate(query_slides ? gallery_bits : query_bits,
                      query_slides ? query_bits : gallery_bits, result, cv::TM_CCORR_NORMED);
    for (const float value : result) {
      if (std::isfinite(value)) best = std::max(best, value);
    }
  }
  return best;
}

cv::Mat1b RandomShape(std::mt19937* random) {
  cv::Mat1b image(128, 128, uint8_t{0});
  std::uniform_int_distribution<int> coordinate(8, 120), radius(6, 50);
  for (int i = 0; i < 3; ++i) {
    cv::ellipse(image, cv::Point(coordinate(*random), coordinate(*random)),
                cv::Size(radius(*random), radius(*random)), coordinate(*random), 0, 360, 255,
                cv::FILLED);
  }
  cv::rectangle(image, cv::Rect(coordinate(*random) / 2, coordinate(*random) / 2, 12, 60), 255,
                cv::FILLED);
  return image;
}

TEST(TemplateMatcherTest, ReductionIsOpenCvsAreaResampling) {
  std::mt19937 random(9);
  for (const int side : {64, 51, 37}) {
    const cv::Mat1b shape = RandomShape(&random);
    std::vector<uint8_t> packed(PackedMaskBytes(128));
    PackMask(shape, packed.data());
    std::vector<uint64_t> rows(static_cast<size_t>(side));
    ReduceMaskRows(packed.data(), 128, side, rows.data());
    const cv::Mat1f reference = Reduce(shape, side);
    for (int y = 0; y < side; ++y) {
      for (int x = 0; x < side; ++x) {
        ASSERT_EQ((rows[y] >> x) & 1, reference(y, x) > 0.5f ? 1u : 0u)
            << side << " " << x << "," << y;
      }
    }
  }
}

TEST(TemplateMatcherTest, EqualsOpenCvMatchTemplateOnTheSameBinaryImages) {
  std::mt19937 random(5);
  for (const int match_size : {64, 48, 32}) {
    TemplateMatchOptions options;
    options.match_size = match_size;
    const TemplateMatcher matcher(options);
    for (int trial = 0; trial < 12; ++trial) {
      const cv::Mat1b query = RandomShape(&random), gallery = RandomShape(&random);
      const auto query_packed = Pack(query), gallery_packed = Pack(gallery);
      std::vector<uint64_t> rows(static_cast<size_t>(match_size));
      ReduceMaskRows(gallery_packed.data(), 128, match_size, rows.data());
      const float ours = matcher.Score(matcher.Prepare(query_packed.data(), 128), rows.data());
      EXPECT_NEAR(ours, OpenCvScore(query, gallery, options), 2e-4)
          << "size " << match_size << " trial " << trial;
    }
  }
}

TEST(TemplateMatcherTest, ScoresAreOneForTheSameMaskAndFallWithDifference) {
  const TemplateMatcher matcher((TemplateMatchOptions()));
  cv::Mat1b disc(128, 128, uint8_t{0});
  cv::circle(disc, cv::Point(64, 64), 60, 255, cv::FILLED);
  cv::Mat1b bar(128, 128, uint8_t{0});
  bar(cv::Rect(0, 44, 128, 40)) = 255;
  cv::Mat1b small(128, 128, uint8_t{0});
  cv::circle(small, cv::Point(64, 64), 48, 255, cv::FILLED);
  auto rows_of = [](const cv::Mat1b& image) {
    std::vector<uint64_t> rows(64);
    ReduceMaskRows(Pack(image).data(), 128, 64, rows.data());
    return rows;
  };
  const auto query = matcher.Prepare(Pack(disc).data(), 128);
  EXPECT_NEAR(matcher.Score(query, rows_of(disc).data()), 1.0f, 1e-6);
  const float disc_bar = matcher.Score(query, rows_of(bar).data());
  EXPECT_LT(disc_bar, 0.8f);
  EXPECT_GT(disc_bar, 0.3f);
  // A disc that fills 80 % of the mask matches the full one at scale 0.8.
  EXPECT_GT(matcher.Score(matcher.Prepare(Pack(small).data(), 128), rows_of(disc).data()), 0.95f);
  // An empty gallery mask matches nothing.
  const std::vector<uint64_t> empty(64, 0);
  EXPECT_EQ(matcher.Score(query, empty.data()), 0.0f);
}

TEST(TemplateMatcherTest, OptionsAreChecked) {
  TemplateMatchOptions options;
  EXPECT_TRUE(options.Check().ok());
  options.scales = {0.1};
  EXPECT_FALSE(options.Check().ok());
  options.scales = {};
  EXPECT_FALSE(options.Check().ok());
  options = TemplateMatchOptions();
  options.match_size = 65;
  EXPECT_FALSE(options.Check().ok());
}

}  // namespace
}  // namespace dmask
