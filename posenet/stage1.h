#pragma once

// Stage 1 of the paper's pose model: training (Adam, step decay, early
// stopping on a validation part of the training split, cross-entropy on
// azimuth + elevation) and evaluation (the spec's overlap-aware azimuth
// accuracy and elevation accuracy, per category).
//
// A model folder holds stage1.pt (the best epoch, a libtorch archive),
// stage1.json (the config, options and curves) and the checkpoints of
// posenet/training_loop.h.

#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "posenet/pose_data.h"
#include "posenet/pose_net.h"
#include "posenet/training_loop.h"

namespace dmask {

struct Stage1TrainingOptions {
  PoseNetConfig net;
  std::string dataset;      // a Pix3D root
  std::string annotations;  // default: DATASET/pix3d.json; or a split file
  std::string features;     // its feature file (dmask features); none for rgb input
  std::string out;          // the model folder
  PoseSchedule schedule;
  double validation = 0.1;  // share of the training samples held out, by a seeded hash of the image
  double fraction = 1.0;    // share of the rest used (the low-data experiments)

  absl::Status Check() const;
};

absl::StatusOr<PoseTrainingSummary> TrainStage1(const Stage1TrainingOptions& options);

// The samples of a dataset as a stage 1 of `net` reads them: their features
// from `features`, or (rgb input) their RGB crops.
absl::StatusOr<PoseSamples> LoadStage1Samples(const PoseNetConfig& net, const std::string& dataset,
                                              const std::string& annotations,
                                              const std::string& features, int threads);

// Loads stage1.pt of a model folder, in eval mode.
absl::StatusOr<Stage1Net> LoadStage1(const std::string& model_dir, PoseNetConfig* config);

// Stage 1's probabilities for every sample (softmax of the logits).
struct Stage1Predictions {
  torch::Tensor azimuth;    // N×azimuth_bins
  torch::Tensor elevation;  // N×elevation_bins
};
absl::StatusOr<Stage1Predictions> PredictStage1(Stage1Net& net, const PoseSamples& samples,
                                                int batch = 256);

// Accuracies of predicted bins, per category and over all samples: azimuth by
// the spec's overlap-aware rule, elevation exact. `top_k` > 1 counts a sample
// as correct when any of its k most probable bins is.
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
PoseAccuracyReport ScoreStage1(const Stage1Predictions& predictions, const PoseSamples& samples,
                               int top_k = 1);
// The same for chosen bins: N or N×k long tensors (k guesses per sample).
PoseAccuracyReport ScorePoseBins(const torch::Tensor& azimuth_bins,
                                 const torch::Tensor& elevation_bins, const PoseSamples& samples);
nlohmann::json PoseAccuracyToJson(const PoseAccuracyReport& report);

}  // namespace dmask
