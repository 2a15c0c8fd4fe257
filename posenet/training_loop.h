#pragma once

// Internal to the pose training (posenet/training.h). The epoch loop both
// pose stages train with (the paper's schedule): Adam with a step decay of
// the learning rate, per-epoch seeds, early stopping on a validation score, the best epoch kept as
// OUT/NAME.pt, and a checkpoint after every epoch (OUT/NAME.weights-E, OUT/NAME.optimizer-E, then
// OUT/NAME.checkpoint.json naming them, written last) from which the same
// command resumes and ends with the same bytes as an uninterrupted run.

#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "posenet/options.h"
#include "posenet/training.h"
#include "torch/nn.h"
#include "torch/optim.h"

namespace dmask {

// A seeded draw in [0, 1) from an image name: the same image gets the same
// draw for a seed and salt, so validation parts and training subsets are
// stable, nested, and the same for both stages.
double SeededDraw(const std::string& image, uint64_t seed, uint64_t salt);

// The schedule as a run's JSON names it (not epochs, threads or progress: a
// run with more epochs continues a checkpoint).
nlohmann::json ScheduleJson(const PoseSchedule& schedule);

namespace internal {

// Rows of `images` held out for validation (a seeded `validation` share) and
// rows trained on (a seeded `fraction` of the rest, nested across fractions).
void SplitForTraining(const std::vector<std::string>& images, uint64_t seed, double validation,
                      double fraction, std::vector<int64_t>* train_rows,
                      std::vector<int64_t>* validation_rows);

// The implicit noexcept move constructor reaches nlohmann::json's, whose
// reset of the moved-from value clang-tidy takes for an allocation; it
// allocates nothing.
// NOLINTNEXTLINE(bugprone-exception-escape)
struct EpochLoopOptions {
  std::string out;     // the model folder
  std::string name;    // "stage1": the files' stem
  nlohmann::json run;  // what a checkpoint must match to be resumed
  std::string label;   // of the progress bar
  PoseSchedule schedule;
};

// Runs the epochs not yet in a checkpoint. Each epoch shuffles the
// `examples` rows (by a per-epoch seed, torch's seed set for the epoch too)
// into batches of schedule.batch and steps the optimizer on
// `batch_loss(rows)`, a scalar; `validate` then returns the validation
// azimuth and elevation accuracies, whose mean picks the epoch kept. Fills
// `summary`'s epochs, best_epoch, resumed and stopped_early.
absl::Status RunEpochLoop(const EpochLoopOptions& options,
                          const std::shared_ptr<torch::nn::Module>& net,
                          torch::optim::Adam& optimizer, int64_t examples,
                          const std::function<torch::Tensor(const torch::Tensor& rows)>& batch_loss,
                          const std::function<absl::StatusOr<PoseEpoch>()>& validate,
                          PoseTrainingSummary* summary);

// Writes OUT/NAME.json: `model` (the run and what serving needs) with the
// curves and counts of `summary`.
absl::Status WriteModelJson(const std::string& path, nlohmann::json model,
                            const PoseTrainingSummary& summary);

}  // namespace internal
}  // namespace dmask
