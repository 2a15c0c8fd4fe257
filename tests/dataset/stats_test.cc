#include "dataset/stats.h"

#include <gtest/gtest.h>

#include <numeric>

#include "tests/support/test_support.h"

namespace dmask {
namespace {

int64_t Sum(const std::vector<int64_t>& counts) {
  return std::accumulate(counts.begin(), counts.end(), int64_t{0});
}

TEST(DatasetStatsTest, RealS1SplitAgreesWithTheSpec) {
  const std::string path = testing::SharedPix3dFile("pix3d_s1_test.json");
  if (path.empty()) GTEST_SKIP() << testing::kNoSharedPix3d;
  auto samples = ReadPix3dAnnotations(path);
  ASSERT_TRUE(samples.ok()) << samples.status();
  const DatasetStats stats = ComputeDatasetStats(*samples, DatasetStatsOptions());
  EXPECT_EQ(stats.samples, 2530);
  EXPECT_EQ(stats.per_category.at("chair"), 1165);
  for (const auto* histogram :
       {&stats.azimuth_histogram, &stats.elevation_histogram, &stats.inplane_histogram,
        &stats.azimuth_bins, &stats.elevation_bins}) {
    EXPECT_EQ(Sum(*histogram), 2530);
  }
  // Most cameras in front and low, as the spec says.
  EXPECT_GT(stats.front_fraction, 0.5);
  EXPECT_GT(stats.low_elevation_fraction, 0.5);
  // Bins 0 and 8 (around the front) hold the most samples.
  EXPECT_GT(stats.azimuth_bins[0], stats.azimuth_bins[4]);
  EXPECT_GT(stats.azimuth_bins[8], stats.azimuth_bins[4]);
  const nlohmann::json json = StatsToJson(stats);
  EXPECT_EQ(json["per_category"]["sofa"], 415);
  EXPECT_EQ(json["azimuth_histogram"]["counts"].size(), 36u);
  EXPECT_NE(StatsToText(stats).find("chair"), std::string::npos);
  const cv::Mat3b plot = PlotStats(stats, path);
  EXPECT_GT(plot.rows, 500);
}

TEST(DatasetStatsTest, HistogramsPutAnglesInTheirSteps) {
  std::vector<Pix3dSample> samples(3);
  samples[0].angles = {5, 15, 0};
  samples[1].angles = {355, -95, 179};
  samples[2].angles = {185, 95, -179};
  samples[2].truncated = true;
  const DatasetStats stats = ComputeDatasetStats(samples, DatasetStatsOptions());
  EXPECT_EQ(stats.azimuth_histogram[0], 1);
  EXPECT_EQ(stats.azimuth_histogram[35], 1);
  EXPECT_EQ(stats.azimuth_histogram[18], 1);
  EXPECT_EQ(stats.elevation_histogram[0], 1);   // below −90 is clamped into the first step
  EXPECT_EQ(stats.elevation_histogram[17], 1);  // above 90 into the last
  EXPECT_EQ(stats.elevation_histogram[10], 1);
  EXPECT_EQ(stats.flags.at("truncated"), 1);
  EXPECT_DOUBLE_EQ(stats.front_fraction, 2.0 / 3.0);
}

}  // namespace
}  // namespace dmask
