#pragma once

// Line charts for reports (loss curves, accuracy against training-set size):
// one image, white background, a legend, axes with ticks. Stateless.

#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace dmask {

struct LineSeries {
  std::string name;
  std::vector<double> x, y;  // the same length; non-finite points are skipped
};

struct LinePlotOptions {
  std::string title;
  std::string x_label, y_label;
  int width = 640;           // pixels
  int height = 400;          // pixels
  bool y_from_zero = false;  // the y axis starts at 0 instead of the data's minimum
};

cv::Mat3b LinePlot(const std::vector<LineSeries>& series, const LinePlotOptions& options);

}  // namespace dmask
