#include "posenet/stage2.h"

#include <torch/optim.h>

#include <algorithm>
#include <chrono>
#include <random>

#include "absl/strings/str_cat.h"
#include "cache/cache.h"
#include "midlevel/torch_file.h"
#include "util/file.h"
#include "util/hash.h"
#include "util/parallel.h"
#include "util/status.h"

namespace dmask {
namespace {

constexpr int kVersion = 1;

nlohmann::json RunJson(const Stage2TrainingOptions& options, const std::string& stage1_hash) {
  nlohmann::json run = ScheduleJson(options.schedule);
  run.update(nlohmann::json{{"kind", "dmask-pose-stage2"},
                            {"version", kVersion},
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

// Every sample's k most probable azimuth bins with their probabilities, and
// the most probable elevation bin.
void TopCandidates(const Stage1Predictions& stage1, int k, TwoStagePredictions* out) {
  const auto top = stage1.azimuth.topk(std::min<int64_t>(k, stage1.azimuth.size(1)), 1);
  out->probabilities = std::get<0>(top).contiguous();
  out->candidates = std::get<1>(top).contiguous();
  out->elevation = stage1.elevation.argmax(1);
}

torch::Tensor MasksOf(const PoseSamples& samples, const torch::Tensor& index) {
  return samples.masks.index_select(0, index).to(torch::kFloat) / 255.0;
}

}  // namespace

const char* CandidateRuleName(CandidateRule rule) {
  return rule == CandidateRule::kAccepted ? "accepted" : "soft";
}

torch::Tensor TwoStagePredictions::Choose(CandidateRule rule) const {
  if (rule == CandidateRule::kSoft) {
    return candidates.gather(1, (scores * probabilities).argmax(1, true)).squeeze(1);
  }
  // Candidates come best first, so argmax Ŷ·P is the first accepted one.
  const torch::Tensor accepted = scores > 0.5;
  const torch::Tensor first = accepted.to(torch::kLong).argmax(1, true);
  const torch::Tensor any = accepted.any(1, true);
  return candidates.gather(1, torch::where(any, first, torch::zeros_like(first))).squeeze(1);
}

absl::Status Stage2TrainingOptions::Check() const {
  if (variant != "paper" && variant != "compact") {
    return absl::InvalidArgumentError(
        absl::StrCat("variant: unknown '", variant, "' (paper or compact)"));
  }
  for (const auto& [value, flag] : {std::pair{&dataset, "--dataset DIR"},
                                    {&features, "--features FILE"},
                                    {&cache, "--cache FILE"},
                                    {&model, "--out DIR (the folder of stage 1)"}}) {
    if (value->empty()) return absl::InvalidArgumentError(absl::StrCat("stage 2 needs ", flag));
  }
  if (candidates < 2 || candidates > 16) {
    return absl::InvalidArgumentError("candidates must be in 2..16");
  }
  DMASK_RETURN_IF_ERROR(schedule.Check());
  if (!(dropout >= 0 && dropout < 1))
    return absl::InvalidArgumentError("dropout must be in [0, 1)");
  return absl::OkStatus();
}

absl::StatusOr<TwoStagePredictions> PredictTwoStage(Stage2Net& net, const Stage1Predictions& stage1,
                                                    const PoseSamples& samples,
                                                    const DMaskBank& bank,
                                                    const torch::Tensor& model_rows, int candidates,
                                                    int batch) {
  const int side = Stage2Side(net->config);
  if (!samples.masks.defined() || samples.masks.size(2) != side || bank.side() != side) {
    return absl::InvalidArgumentError(
        absl::StrCat("stage 2 (", net->config.variant, ") compares masks at ", side, "×", side));
  }
  if (stage1.azimuth.size(0) != samples.size() || model_rows.size(0) != samples.size()) {
    return absl::InvalidArgumentError("stage 2: predictions, samples and models disagree in count");
  }
  TwoStagePredictions out;
  TopCandidates(stage1, candidates, &out);
  const int64_t k = out.candidates.size(1);
  try {
    torch::NoGradGuard no_grad;
    net->eval();
    std::vector<torch::Tensor> logits;
    // One row per (sample, candidate), sample-major.
    const torch::Tensor sample_of = torch::arange(samples.size()).repeat_interleave(k);
    const torch::Tensor azimuth = out.candidates.reshape({-1});
    const torch::Tensor elevation = out.elevation.repeat_interleave(k);
    for (int64_t first = 0; first < sample_of.size(0); first += batch) {
      const int64_t n = std::min<int64_t>(batch, sample_of.size(0) - first);
      const torch::Tensor index = sample_of.slice(0, first, first + n);
      logits.push_back(net->forward(
          samples.features.index_select(0, index), MasksOf(samples, index),
          bank.Gather(model_rows.index_select(0, index), azimuth.slice(0, first, first + n),
                      elevation.slice(0, first, first + n))));
    }
    out.scores = torch::sigmoid(torch::cat(logits)).reshape({samples.size(), k});
  } catch (const c10::Error& error) {
    return absl::InvalidArgumentError(
        absl::StrCat("stage 2 failed: ", error.what_without_backtrace()));
  }
  return out;
}

absl::StatusOr<Stage2Net> LoadStage2(const std::string& model_dir, int* candidates) {
  const std::string json_path = model_dir + "/stage2.json";
  DMASK_ASSIGN_OR_RETURN(const nlohmann::json json, internal::ReadJsonObject(json_path));
  if (json.value("kind", "") != "dmask-pose-stage2" || json.value("version", 0) != kVersion) {
    return absl::InvalidArgumentError(
        absl::StrCat(json_path, " is not a stage-2 model of this dmask (kind, version)"));
  }
  DMASK_ASSIGN_OR_RETURN(const Hash128 stage1_file, HashFile(model_dir + "/stage1.pt"));
  const std::string stage1_hash = stage1_file.ToHex();
  if (json.value("stage1", "") != stage1_hash) {
    return absl::FailedPreconditionError(
        absl::StrCat(json_path, " was trained on another stage 1 than ", model_dir,
                     "/stage1.pt; train stage 2 again"));
  }
  PoseNetConfig config;
  DMASK_ASSIGN_OR_RETURN(Stage1Net stage1, LoadStage1(model_dir, &config));
  config.variant = json.value("variant", "");
  config.dropout = json.value("dropout", 0.0);
  *candidates = json.value("candidates", 0);
  if (absl::Status status = config.Check(); !status.ok() || *candidates < 2) {
    return absl::InvalidArgumentError(absl::StrCat(json_path, ": bad variant or candidates"));
  }
  Stage2Net model(config);
  DMASK_RETURN_IF_ERROR(LoadTorch(model, model_dir + "/stage2.pt", "the stage-2 model"));
  model->eval();
  return model;
}

absl::StatusOr<PoseTrainingSummary> TrainStage2(const Stage2TrainingOptions& options) {
  DMASK_RETURN_IF_ERROR(options.Check());
  const auto start = std::chrono::steady_clock::now();
  const int threads = options.schedule.threads > 0 ? options.schedule.threads : HardwareThreads();
  torch::set_num_threads(threads);
  const std::string stage1_json = options.model + "/stage1.json";
  DMASK_ASSIGN_OR_RETURN(const nlohmann::json stage1_run, internal::ReadJsonObject(stage1_json));
  PoseNetConfig config;
  DMASK_ASSIGN_OR_RETURN(Stage1Net stage1, LoadStage1(options.model, &config));
  DMASK_ASSIGN_OR_RETURN(const Hash128 stage1_file, HashFile(options.model + "/stage1.pt"));
  const std::string stage1_hash = stage1_file.ToHex();
  if (config.input != "features") {
    return absl::InvalidArgumentError(absl::StrCat(
        stage1_json, ": stage 2 compares mid-level features; this stage 1 reads ", config.input));
  }
  config.variant = options.variant;
  config.dropout = options.dropout;
  const int side = Stage2Side(config);

  const GridSpec& grid = config.grid;
  DMASK_ASSIGN_OR_RETURN(PoseSamples all, LoadPoseSamples(options.dataset, options.annotations,
                                                          options.features, grid));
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
  TopCandidates(train_stage1, options.candidates, &train_candidates);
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
          net->forward(train.features.index_select(0, sample), MasksOf(train, sample),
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
