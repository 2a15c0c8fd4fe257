#pragma once

// How well one of dmask's own encoders (with its decoder) does its proxy task
// on a dataset kept apart from its training: errors over every pixel of the
// crop and over the object's pixels, with a picture sheet (input, prediction,
// target). Predictions are resized to `eval_size` and compared with targets
// cropped at that size, so encoders of any input size are compared alike.

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "midlevel/options.h"

namespace dmask {

// Angular errors of normals, in degrees.
struct AngularErrorStats {
  int64_t pixels = 0;
  double mean = 0, median = 0;
  double under_11_25 = 0, under_22_5 = 0, under_30 = 0;  // fractions of the pixels
};

// Accumulates angular errors (a histogram at 0.01°: the median to that).
class AngularErrorAccumulator {
 public:
  AngularErrorAccumulator();
  // `predicted`, `truth`: CV_32FC3 normals (any length; normalised here);
  // pixels where `weight` < 0.5 are left out.
  void Add(const cv::Mat& predicted, const cv::Mat& truth, const cv::Mat1f& weight);
  AngularErrorStats Stats() const;

 private:
  std::vector<int64_t> histogram_;
  double sum_ = 0;
  int64_t count_ = 0;
};

struct ProxyEvalReport {
  std::string task;
  int input_size = 0, eval_size = 0;
  int64_t images = 0;
  double l1_all = 0, l1_object = 0;  // mean |prediction − target| in [−1, 1] units
  std::optional<AngularErrorStats> angular_all, angular_object;  // normal only
  cv::Mat3b sheet;  // one row per picture: input | prediction | target
};

absl::StatusOr<ProxyEvalReport> EvaluateProxyTask(const ProxyEvalOptions& options);

nlohmann::json ProxyEvalToJson(const ProxyEvalReport& report);
std::string ProxyEvalToText(const ProxyEvalReport& report);

// The train and validation loss curves in an encoder's PATH.json, as a chart.
absl::StatusOr<cv::Mat3b> PlotTrainingCurves(const std::string& encoder);

}  // namespace dmask
