#include "plot/confusion_plot.h"

#include <gtest/gtest.h>

namespace dmask {
namespace {

TEST(ConfusionPlotTest, ShadesEachCellByItsRowShare) {
  ConfusionPlotOptions options;
  options.cell = 40;
  const cv::Mat3b image = ConfusionPlot({{9, 1}, {0, 0}}, options);
  ASSERT_EQ(image.size(), cv::Size(70 + 2 * 40 + 16, 46 + 2 * 40 + 44));
  // A corner pixel of each cell, clear of its text: the 90 % cell is dark,
  // the 10 % cell pale, an empty row white.
  const cv::Vec3b full = image(46 + 2, 70 + 2), some = image(46 + 2, 70 + 40 + 2);
  const cv::Vec3b none = image(46 + 40 + 2, 70 + 2);
  EXPECT_LT(full[2], 60);
  EXPECT_GT(some[2], 200);
  EXPECT_EQ(none, cv::Vec3b(255, 255, 255));
  EXPECT_FALSE(ConfusionPlot({}, options).empty());
}

}  // namespace
}  // namespace dmask
