#include "plot/confusion_plot.h"

#include <algorithm>
#include <opencv2/imgproc.hpp>

namespace dmask {

cv::Mat3b ConfusionPlot(const std::vector<std::vector<int64_t>>& counts,
                        const ConfusionPlotOptions& options) {
  const int n = static_cast<int>(counts.size());
  const int cell = std::max(options.cell, 16);
  const int left = 70, top = 46, right = 16, bottom = 44;
  cv::Mat3b image(top + n * cell + bottom, left + n * cell + right, cv::Vec3b(255, 255, 255));
  const cv::Scalar ink(40, 40, 40);
  const auto label = [&](int i) {
    return i < static_cast<int>(options.labels.size()) ? options.labels[static_cast<size_t>(i)]
                                                       : std::to_string(i);
  };
  cv::putText(image, options.title, {left, 20}, cv::FONT_HERSHEY_SIMPLEX, 0.5, ink, 1, cv::LINE_AA);
  for (int t = 0; t < n; ++t) {
    int64_t total = 0;
    for (const int64_t count : counts[static_cast<size_t>(t)]) total += count;
    for (int a = 0; a < n; ++a) {
      const int64_t count = a < static_cast<int>(counts[static_cast<size_t>(t)].size())
                                ? counts[static_cast<size_t>(t)][static_cast<size_t>(a)]
                                : 0;
      const double share = total > 0 ? static_cast<double>(count) / static_cast<double>(total) : 0;
      // White to a dark blue (BGR), by the row share.
      const cv::Vec3b shade(static_cast<uint8_t>(255 - 140 * share),
                            static_cast<uint8_t>(255 - 200 * share),
                            static_cast<uint8_t>(255 - 230 * share));
      const cv::Rect box(left + a * cell, top + t * cell, cell, cell);
      image(box).setTo(shade);
      cv::rectangle(image, box, cv::Scalar(225, 225, 225), 1);
      if (count > 0) {
        cv::putText(image, std::to_string(count), {box.x + 4, box.y + cell / 2 + 4},
                    cv::FONT_HERSHEY_SIMPLEX, 0.36, share > 0.5 ? cv::Scalar(255, 255, 255) : ink,
                    1, cv::LINE_AA);
      }
    }
    cv::putText(image, label(t), {8, top + t * cell + cell / 2 + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.38,
                ink, 1, cv::LINE_AA);
    cv::putText(image, label(t), {left + t * cell + 4, top + n * cell + 16},
                cv::FONT_HERSHEY_SIMPLEX, 0.38, ink, 1, cv::LINE_AA);
  }
  cv::putText(image, "true (rows) / answered (columns)", {left, top + n * cell + 36},
              cv::FONT_HERSHEY_SIMPLEX, 0.4, ink, 1, cv::LINE_AA);
  return image;
}

}  // namespace dmask
