#include "posenet/accuracy.h"

#include <algorithm>
#include <tuple>

namespace dmask {

PoseAccuracyReport ScoreStage1(const Stage1Predictions& predictions, const PoseSamples& samples,
                               int top_k) {
  const int64_t k_az = std::min<int64_t>(top_k, predictions.azimuth.size(1));
  const int64_t k_el = std::min<int64_t>(top_k, predictions.elevation.size(1));
  return ScorePoseBins(std::get<1>(predictions.azimuth.topk(k_az, 1)),
                       std::get<1>(predictions.elevation.topk(k_el, 1)), samples);
}

PoseAccuracyReport ScorePoseBins(const torch::Tensor& azimuth_bins,
                                 const torch::Tensor& elevation_bins, const PoseSamples& samples) {
  PoseAccuracyReport report;
  const torch::Tensor azimuth = azimuth_bins.reshape({samples.size(), -1}).contiguous();
  const torch::Tensor elevation = elevation_bins.reshape({samples.size(), -1}).contiguous();
  const int64_t k_az = azimuth.size(1), k_el = elevation.size(1);
  const auto* az = azimuth.data_ptr<int64_t>();
  const auto* el = elevation.data_ptr<int64_t>();
  const auto* true_el = samples.elevation.data_ptr<int64_t>();
  for (int64_t i = 0; i < samples.size(); ++i) {
    const std::vector<int>& accepted = samples.accepted_azimuth[static_cast<size_t>(i)];
    bool azimuth_ok = false, elevation_ok = false;
    for (int64_t k = 0; k < k_az; ++k) {
      azimuth_ok |= std::find(accepted.begin(), accepted.end(), az[i * k_az + k]) != accepted.end();
    }
    for (int64_t k = 0; k < k_el; ++k) elevation_ok |= el[i * k_el + k] == true_el[i];
    for (PoseAccuracy* accuracy :
         {&report.per_category[samples.categories[static_cast<size_t>(i)]], &report.all}) {
      ++accuracy->samples;
      accuracy->azimuth += azimuth_ok;
      accuracy->elevation += elevation_ok;
    }
  }
  if (report.all.samples > 0) {
    report.all.azimuth /= static_cast<double>(report.all.samples);
    report.all.elevation /= static_cast<double>(report.all.samples);
  }
  for (auto& [category, accuracy] : report.per_category) {
    accuracy.azimuth /= static_cast<double>(accuracy.samples);
    accuracy.elevation /= static_cast<double>(accuracy.samples);
    report.mean_azimuth += accuracy.azimuth / static_cast<double>(report.per_category.size());
    report.mean_elevation += accuracy.elevation / static_cast<double>(report.per_category.size());
  }
  return report;
}

nlohmann::json PoseAccuracyToJson(const PoseAccuracyReport& report) {
  nlohmann::json categories = nlohmann::json::object();
  for (const auto& [category, accuracy] : report.per_category) {
    categories[category] = {{"samples", accuracy.samples},
                            {"azimuth", accuracy.azimuth},
                            {"elevation", accuracy.elevation}};
  }
  return {{"per_category", categories},          {"samples", report.all.samples},
          {"azimuth", report.all.azimuth},       {"elevation", report.all.elevation},
          {"mean_azimuth", report.mean_azimuth}, {"mean_elevation", report.mean_elevation}};
}

}  // namespace dmask
