#pragma once

// Training the paper's two pose stages (stage 1: azimuth and elevation bins
// by cross-entropy; stage 2: candidate D-masks by binary cross-entropy), on
// the schedule and checkpoints of posenet/training_loop.h. No libtorch in
// this header: what a run reports is plain values.
//
// A model folder gets stageN.pt (the best epoch, a libtorch archive),
// stageN.json (the config, options and curves) and the checkpoints; the same
// command run again resumes from them. Stage 2 reads the candidates from the
// trained stage 1 of the same folder, labels a candidate right when the
// spec's overlap rule accepts its bin, and holds out the images stage 1 held
// out; its stage2.json names the stage 1 it was trained on.

#include <cstdint>
#include <nlohmann/json.hpp>
#include <vector>

#include "absl/status/statusor.h"
#include "posenet/options.h"

namespace dmask {

struct PoseEpoch {
  double train_loss = 0;
  double validation_azimuth = 0, validation_elevation = 0;  // accuracies in [0, 1]
};

struct PoseTrainingSummary {
  std::vector<PoseEpoch> epochs;
  int best_epoch = 0;  // 1-based
  int64_t train_samples = 0, validation_samples = 0;
  bool resumed = false;
  bool stopped_early = false;
  double seconds = 0;
};

// The per-epoch curves as the model JSON keeps them.
nlohmann::json EpochsJson(const std::vector<PoseEpoch>& epochs);

absl::StatusOr<PoseTrainingSummary> TrainStage1(const Stage1TrainingOptions& options);
absl::StatusOr<PoseTrainingSummary> TrainStage2(const Stage2TrainingOptions& options);

}  // namespace dmask
