// TrainStage2 (posenet/training.h).

#include <torch/optim.h>

#include <algorithm>
#include <chrono>
#include <vector>

#include "absl/strings/str_cat.h"
#include "cache/cache.h"
#include "posenet/accuracy.h"
#include "posenet/model_files.h"
#include "posenet/stage2.h"
#include "posenet/training.h"
#include "posenet/training_loop.h"
#include "util/file.h"
#include "util/parallel.h"
#include "util/status.h"

namespace dmask {
namespace {

nlohmann::json RunJson(const Stage2TrainingOptions& options, const std::string& stage1_hash) {
  nlohmann::json run = ScheduleJson(options.schedule);
  run.update(nlohmann::json{{"kind", internal::kStage2Kind},
                            {"version", internal::kModelVersion},
                            {"variant", options.variant},
                            {"dropout", options.dropout},
                            {"stage1", stage1_hash},
                            {"dataset", options.dataset},
                            {"annotations", options.annotations},
                            {"features", options.features},
                            {"cache", options.cache},
                            {"candidates", options.candidates}});
  return run;
}

}  // namespace

absl::StatusOr<PoseTrainingSummary> TrainStage2(const Stage2TrainingOptions& options) {
  DMASK_RETURN_IF_ERROR(options.Check());
  const auto start = std::chrono::steady_clock::now();
  const int threads = options.schedule.threads > 0 ? options.schedule.threads : HardwareThreads();
  torch::set_num_threads(threads);
  const std::string stage1_json = options.model + "/stage1.json";
  DMASK_ASSIGN_OR_RETURN(const nlohmann::json stage1_run, internal::ReadJsonObject(stage1_json));
  PoseNetConfig config;
  DMASK_ASSIGN_OR_RETURN(Stage1Net stage1, LoadStage1(options.model, &config));
  DMASK_ASSIGN_OR_RETURN(const std::string stage1_hash, internal::Stage1Hash(options.model));
  if (config.input != "features") {
    return absl::InvalidArgumentError(absl::StrCat(
        stage1_json, ": stage 2 compares mid-level features; this stage 1 reads ", config.input));
  }
  config.variant = options.variant;
  config.dropout = options.dropout;
  const int side = Stage2Side(config);

  const GridSpec& grid = config.grid;
  DMASK_ASSIGN_OR_RETURN(
      PoseSamples all,
      LoadStage1Samples(config, options.dataset, options.annotations, options.features, threads));
  DMASK_RETURN_IF_ERROR(LoadSampleMasks(options.dataset, options.annotations, side, threads, &all));
  DMASK_ASSIGN_OR_RETURN(const auto cache, CacheReader::Open(options.cache));
  if (cache->options().grid.azimuth_bins != grid.azimuth_bins ||
      cache->options().grid.elevation_bins != grid.elevation_bins) {
    return absl::InvalidArgumentError(
        absl::StrCat(options.cache, " holds a ", cache->options().grid.azimuth_bins, "×",
                     cache->options().grid.elevation_bins, " grid; stage 1 has ", grid.azimuth_bins,
                     "×", grid.elevation_bins, " bins"));
  }
  DMASK_ASSIGN_OR_RETURN(const DMaskBank bank,
                         DMaskBank::Create(*cache, all.models, side, all.crop_margin, threads));

  // Stage 1's held-out images stay held out, and its share of the rest (the
  // low-data runs) is stage 2's.
  std::vector<int64_t> train_rows, validation_rows;
  internal::SplitForTraining(all.images, stage1_run.value("seed", uint64_t{1}),
                             stage1_run.value("validation", 0.1), stage1_run.value("fraction", 1.0),
                             &train_rows, &validation_rows);
  if (train_rows.size() < 2 || validation_rows.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat(options.dataset, ": ", all.size(), " samples are too few to train on"));
  }
  const PoseSamples train = all.Select(train_rows);
  const PoseSamples validation = all.Select(validation_rows);
  DMASK_ASSIGN_OR_RETURN(const torch::Tensor train_models, bank.Rows(train.models));
  DMASK_ASSIGN_OR_RETURN(const torch::Tensor validation_models, bank.Rows(validation.models));
  DMASK_ASSIGN_OR_RETURN(const Stage1Predictions train_stage1, PredictStage1(stage1, train));
  DMASK_ASSIGN_OR_RETURN(const Stage1Predictions validation_stage1,
                         PredictStage1(stage1, validation));
  TwoStagePredictions train_candidates;
  internal::TopCandidates(train_stage1, options.candidates, &train_candidates);
  const int64_t k = train_candidates.candidates.size(1);
  // One example per (sample, candidate), sample-major, labelled by the spec's
  // overlap rule.
  torch::Tensor labels = torch::zeros({train.size() * k});
  {
    auto label = labels.accessor<float, 1>();
    const auto candidate = train_candidates.candidates.accessor<int64_t, 2>();
    for (int64_t i = 0; i < train.size(); ++i) {
      const std::vector<int>& accepted = train.accepted_azimuth[static_cast<size_t>(i)];
      for (int64_t c = 0; c < k; ++c) {
        label[i * k + c] =
            std::find(accepted.begin(), accepted.end(), candidate[i][c]) != accepted.end() ? 1.0f
                                                                                           : 0.0f;
      }
    }
  }
  const torch::Tensor example_azimuth = train_candidates.candidates.reshape({-1});
  const torch::Tensor example_elevation = train_candidates.elevation.repeat_interleave(k);

  DMASK_RETURN_IF_ERROR(MakeDirectories(options.model));
  internal::EpochLoopOptions loop;
  loop.schedule = options.schedule;
  loop.out = options.model;
  loop.name = "stage2";
  loop.run = RunJson(options, stage1_hash);
  loop.label = "stage 2";

  PoseTrainingSummary summary;
  summary.train_samples = train.size();
  summary.validation_samples = validation.size();
  try {
    torch::manual_seed(options.schedule.seed);
    Stage2Net net(config);
    torch::optim::Adam optimizer(net->parameters(),
                                 torch::optim::AdamOptions(options.schedule.learning_rate));
    // Rows are examples: sample-major, k candidates per sample.
    const auto batch_loss = [&](const torch::Tensor& example) {
      const torch::Tensor sample = torch::floor_divide(example, k);
      const torch::Tensor logits =
          net->forward(train.features.index_select(0, sample), MaskRows(train.masks, sample),
                       bank.Gather(train_models.index_select(0, sample),
                                   example_azimuth.index_select(0, example),
                                   example_elevation.index_select(0, example)));
      return torch::binary_cross_entropy_with_logits(logits, labels.index_select(0, example));
    };
    const auto validate = [&]() -> absl::StatusOr<PoseEpoch> {
      DMASK_ASSIGN_OR_RETURN(const TwoStagePredictions predictions,
                             PredictTwoStage(net, validation_stage1, validation, bank,
                                             validation_models, options.candidates));
      const PoseAccuracyReport scores = ScorePoseBins(predictions.Choose(kDefaultCandidateRule),
                                                      predictions.elevation, validation);
      return PoseEpoch{0, scores.all.azimuth, scores.all.elevation};
    };
    DMASK_RETURN_IF_ERROR(internal::RunEpochLoop(loop, net.ptr(), optimizer, labels.size(0),
                                                 batch_loss, validate, &summary));
  } catch (const c10::Error& error) {
    return absl::InternalError(
        absl::StrCat("stage-2 training failed: ", error.what_without_backtrace()));
  }
  DMASK_RETURN_IF_ERROR(
      internal::WriteModelJson(options.model + "/stage2.json", loop.run, summary));
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace dmask
