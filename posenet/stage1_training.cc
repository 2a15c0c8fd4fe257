// TrainStage1 (posenet/training.h).

#include <torch/optim.h>

#include <chrono>
#include <filesystem>
#include <vector>

#include "absl/strings/str_cat.h"
#include "posenet/accuracy.h"
#include "posenet/model_files.h"
#include "posenet/stage1.h"
#include "posenet/training.h"
#include "posenet/training_loop.h"
#include "util/file.h"
#include "util/parallel.h"
#include "util/status.h"

namespace dmask {
namespace {

// What a checkpoint must agree with to be resumed (not epochs, threads or
// progress: more epochs continue a run).
nlohmann::json RunJson(const Stage1TrainingOptions& options) {
  nlohmann::json run = ScheduleJson(options.schedule);
  run.update(nlohmann::json{{"kind", internal::kStage1Kind},
                            {"version", internal::kModelVersion},
                            {"net", internal::NetJson(options.net)},
                            {"dataset", options.dataset},
                            {"annotations", options.annotations},
                            {"features", options.features},
                            {"validation", options.validation},
                            {"fraction", options.fraction},
                            {"mirror", options.mirror},
                            {"mirror_features", options.mirror_features}});
  return run;
}

}  // namespace

absl::StatusOr<PoseTrainingSummary> TrainStage1(const Stage1TrainingOptions& options) {
  DMASK_RETURN_IF_ERROR(options.Check());
  const auto start = std::chrono::steady_clock::now();
  const int threads = options.schedule.threads > 0 ? options.schedule.threads : HardwareThreads();
  torch::set_num_threads(threads);
  DMASK_ASSIGN_OR_RETURN(const PoseSamples all,
                         LoadStage1Samples(options.net, options.dataset, options.annotations,
                                           options.features, threads));
  if (all.features.size(1) != options.net.input_channels) {
    return absl::InvalidArgumentError(
        absl::StrCat(options.features, " holds ", all.features.size(1),
                     " feature channels; the network takes ", options.net.input_channels));
  }
  std::vector<int64_t> train_rows, validation_rows;
  internal::SplitForTraining(all.images, options.schedule.seed, options.validation,
                             options.fraction, &train_rows, &validation_rows);
  if (train_rows.size() < 2 || validation_rows.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat(options.dataset, ": ", all.size(), " samples are too few to train on (",
                     train_rows.size(), " train, ", validation_rows.size(), " validation)"));
  }
  const PoseSamples train = all.Select(train_rows);
  const PoseSamples validation = all.Select(validation_rows);
  // Mirror augmentation: the training rows' mirrored view, its labels mirrored
  // (its rows are the same images: both views follow the annotations).
  const bool augment = options.mirror;
  PoseSamples mirrored;
  if (augment) {
    DMASK_ASSIGN_OR_RETURN(const PoseSamples mirrored_all,
                           MirroredStage1Samples(options.net, all, options.dataset,
                                                 options.annotations, options.mirror_features));
    mirrored = mirrored_all.Select(train_rows);
    mirrored.azimuth = MirroredAzimuthBins(mirrored.azimuth, options.net.grid.azimuth_bins);
  }

  DMASK_RETURN_IF_ERROR(MakeDirectories(options.out));
  internal::EpochLoopOptions loop;
  loop.schedule = options.schedule;
  loop.out = options.out;
  loop.name = "stage1";
  loop.run = RunJson(options);
  loop.label = "stage 1";

  PoseTrainingSummary summary;
  summary.train_samples = train.size();
  summary.validation_samples = validation.size();
  try {
    torch::manual_seed(options.schedule.seed);
    Stage1Net net(options.net);
    torch::optim::Adam optimizer(net->parameters(),
                                 torch::optim::AdamOptions(options.schedule.learning_rate));
    const auto batch_loss = [&](const torch::Tensor& rows) {
      torch::Tensor features = train.features.index_select(0, rows);
      torch::Tensor masks = MaskRows(train.stage1_masks, rows);
      torch::Tensor azimuth = train.azimuth.index_select(0, rows);
      if (augment) {
        // Half the rows as their mirrors, drawn from torch's per-epoch seed
        // (a resumed run draws the same).
        const torch::Tensor flip = torch::rand({rows.size(0)}) < 0.5;
        features = torch::where(flip.view({-1, 1, 1, 1}), mirrored.features.index_select(0, rows),
                                features);
        if (masks.defined()) {
          masks =
              torch::where(flip.view({-1, 1, 1, 1}), MaskRows(mirrored.stage1_masks, rows), masks);
        }
        azimuth = torch::where(flip, mirrored.azimuth.index_select(0, rows), azimuth);
      }
      const Stage1Logits logits = net->forward(features, masks);
      return torch::cross_entropy_loss(logits.azimuth, azimuth) +
             torch::cross_entropy_loss(logits.elevation, train.elevation.index_select(0, rows));
    };
    const auto validate = [&]() -> absl::StatusOr<PoseEpoch> {
      DMASK_ASSIGN_OR_RETURN(const Stage1Predictions predictions, PredictStage1(net, validation));
      const PoseAccuracyReport scores = ScoreStage1(predictions, validation);
      return PoseEpoch{0, scores.all.azimuth, scores.all.elevation};
    };
    DMASK_RETURN_IF_ERROR(internal::RunEpochLoop(loop, net.ptr(), optimizer, train.size(),
                                                 batch_loss, validate, &summary));
  } catch (const c10::Error& error) {
    return absl::InternalError(
        absl::StrCat("stage-1 training failed: ", error.what_without_backtrace()));
  }
  nlohmann::json model = loop.run;
  // What serving needs to make the features again: the encoders (paths
  // relative to the model folder, checked by hash) and the crop.
  model["encoders"] = nlohmann::json::array();
  for (nlohmann::json encoder : all.encoders) {
    const std::filesystem::path path = encoder.value("path", "");
    std::error_code error;
    const std::filesystem::path relative =
        std::filesystem::relative(std::filesystem::absolute(path, error),
                                  std::filesystem::absolute(options.out, error), error);
    if (!error && !relative.empty()) encoder["path"] = relative.string();
    model["encoders"].push_back(encoder);
  }
  model["crop_margin"] = all.crop_margin;
  DMASK_RETURN_IF_ERROR(internal::WriteModelJson(options.out + "/stage1.json", model, summary));
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace dmask
