#include "plot/line_plot.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

namespace dmask {
namespace {

int PixelsOf(const cv::Mat3b& image, const cv::Vec3b& colour) {
  int count = 0;
  for (int r = 0; r < image.rows; ++r)
    for (int c = 0; c < image.cols; ++c) count += image(r, c) == colour;
  return count;
}

TEST(LinePlotTest, DrawsEverySeriesInItsColour) {
  LinePlotOptions options;
  options.title = "loss";
  options.width = 320;
  options.height = 200;
  const LineSeries rising{"rising", {1, 2, 3}, {0.1, 0.2, 0.3}};
  const LineSeries falling{"falling", {1, 2, 3}, {0.3, std::nan(""), 0.1}};
  const cv::Mat3b image = LinePlot({rising, falling}, options);
  ASSERT_EQ(image.size(), cv::Size(320, 200));
  EXPECT_GT(PixelsOf(image, {178, 114, 0}), 50);  // the first series' blue
  EXPECT_GT(PixelsOf(image, {0, 94, 213}), 50);   // the second's vermilion
}

TEST(LinePlotTest, EmptyAndFlatSeriesStillGiveAChart) {
  LinePlotOptions options;
  EXPECT_EQ(LinePlot({}, options).size(), cv::Size(options.width, options.height));
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(LinePlot({{"flat", {1, 2}, {5, 5}}, {"bad", {inf}, {1}}}, options).empty());
}

}  // namespace
}  // namespace dmask
