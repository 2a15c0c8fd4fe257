#pragma once

// Accuracies of predicted pose bins, per category and over all samples:
// azimuth by the spec's overlap-aware rule, elevation exact. Training
// validates with them, `dmask eval` reports them.

#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "posenet/pose_data.h"
#include "posenet/stage1.h"
#include "torch/types.h"

namespace dmask {

struct PoseAccuracy {
  int64_t samples = 0;
  double azimuth = 0, elevation = 0;
};
struct PoseAccuracyReport {
  std::map<std::string, PoseAccuracy> per_category;
  PoseAccuracy all;
  // The paper's "mean": the mean over categories of the per-category figures.
  double mean_azimuth = 0, mean_elevation = 0;
};

// Stage 1's most probable bins; `top_k` > 1 counts a sample as correct when
// any of its k most probable bins is.
PoseAccuracyReport ScoreStage1(const Stage1Predictions& predictions, const PoseSamples& samples,
                               int top_k = 1);
// The same for chosen bins: N or N×k long tensors (k guesses per sample).
PoseAccuracyReport ScorePoseBins(const torch::Tensor& azimuth_bins,
                                 const torch::Tensor& elevation_bins, const PoseSamples& samples);
nlohmann::json PoseAccuracyToJson(const PoseAccuracyReport& report);

}  // namespace dmask
