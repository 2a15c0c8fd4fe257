#pragma once

// A confusion matrix as a picture: one cell per (true, answered) class, its
// shade the share of the true class's samples (each row sums to 1), the count
// written in it. Stateless.

#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace dmask {

struct ConfusionPlotOptions {
  std::string title;
  std::vector<std::string> labels;  // per class; empty: the class indices
  int cell = 44;                    // pixels per cell
};

// `counts[t][a]`: samples of true class t answered as a; a square table.
cv::Mat3b ConfusionPlot(const std::vector<std::vector<int64_t>>& counts,
                        const ConfusionPlotOptions& options);

}  // namespace dmask
