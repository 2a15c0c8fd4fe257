#include "posenet/stage1.h"

#include <torch/optim.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <random>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "midlevel/torch_file.h"
#include "util/file.h"
#include "util/parallel.h"
#include "util/status.h"

namespace dmask {
namespace {

constexpr int kVersion = 1;

nlohmann::json NetJson(const PoseNetConfig& net) {
  return {{"variant", net.variant},
          {"input", net.input},
          {"input_channels", net.input_channels},
          {"azimuth_bins", net.grid.azimuth_bins},
          {"elevation_bins", net.grid.elevation_bins},
          {"dropout", net.dropout}};
}

// What a checkpoint must agree with to be resumed (not epochs, threads or
// progress: more epochs continue a run).
nlohmann::json RunJson(const Stage1TrainingOptions& options) {
  nlohmann::json run = ScheduleJson(options.schedule);
  run.update(nlohmann::json{{"kind", "dmask-pose-stage1"},
                            {"version", kVersion},
                            {"net", NetJson(options.net)},
                            {"dataset", options.dataset},
                            {"annotations", options.annotations},
                            {"features", options.features},
                            {"validation", options.validation},
                            {"fraction", options.fraction}});
  return run;
}

}  // namespace

absl::Status Stage1TrainingOptions::Check() const {
  DMASK_RETURN_IF_ERROR(net.Check());
  if (dataset.empty()) return absl::InvalidArgumentError("training needs --dataset DIR");
  if (features.empty() == (net.input == "features")) {
    return absl::InvalidArgumentError(net.input == "features"
                                          ? "training needs --features FILE"
                                          : "rgb input reads the images; give no --features");
  }
  if (out.empty()) return absl::InvalidArgumentError("training needs --out DIR");
  DMASK_RETURN_IF_ERROR(schedule.Check());
  if (!(validation > 0 && validation < 1)) {
    return absl::InvalidArgumentError("validation share must be in (0, 1)");
  }
  if (!(fraction > 0 && fraction <= 1)) {
    return absl::InvalidArgumentError("fraction must be in (0, 1]");
  }
  return absl::OkStatus();
}

absl::StatusOr<PoseSamples> LoadStage1Samples(const PoseNetConfig& net, const std::string& dataset,
                                              const std::string& annotations,
                                              const std::string& features, int threads) {
  if (net.input == "rgb") {
    return LoadRgbPoseSamples(dataset, annotations, net.grid, kRgbInputSize, threads);
  }
  return LoadPoseSamples(dataset, annotations, features, net.grid);
}

absl::StatusOr<Stage1Net> LoadStage1(const std::string& model_dir, PoseNetConfig* config) {
  const std::string json_path = model_dir + "/stage1.json";
  DMASK_ASSIGN_OR_RETURN(const nlohmann::json json, internal::ReadJsonObject(json_path));
  if (json.value("kind", "") != "dmask-pose-stage1" || json.value("version", 0) != kVersion ||
      !json.contains("net") || !json["net"].is_object()) {
    return absl::InvalidArgumentError(
        absl::StrCat(json_path, " is not a stage-1 model of this dmask (kind, version)"));
  }
  const nlohmann::json& net = json["net"];
  config->variant = net.value("variant", "");
  config->input = net.value("input", "features");
  config->input_channels = net.value("input_channels", 0);
  config->grid.azimuth_bins = net.value("azimuth_bins", 0);
  config->grid.elevation_bins = net.value("elevation_bins", 0);
  config->dropout = net.value("dropout", 0.0);
  if (absl::Status status = config->Check(); !status.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(json_path, ": ", status.message()));
  }
  Stage1Net model(*config);
  DMASK_RETURN_IF_ERROR(LoadTorch(model, model_dir + "/stage1.pt", "the stage-1 model"));
  model->eval();
  return model;
}

absl::StatusOr<Stage1Predictions> PredictStage1(Stage1Net& net, const PoseSamples& samples,
                                                int batch) {
  if (samples.features.dim() != 4 || samples.features.size(1) != net->config.input_channels) {
    return absl::InvalidArgumentError(
        absl::StrCat("stage 1 takes ", net->config.input_channels, " feature channels, got ",
                     samples.features.dim() == 4 ? samples.features.size(1) : 0));
  }
  Stage1Predictions out;
  try {
    torch::NoGradGuard no_grad;
    net->eval();
    std::vector<torch::Tensor> azimuth, elevation;
    for (int64_t first = 0; first < samples.size(); first += batch) {
      const int64_t n = std::min<int64_t>(batch, samples.size() - first);
      const Stage1Logits logits = net->forward(samples.features.slice(0, first, first + n));
      azimuth.push_back(torch::softmax(logits.azimuth, 1));
      elevation.push_back(torch::softmax(logits.elevation, 1));
    }
    out.azimuth = torch::cat(azimuth);
    out.elevation = torch::cat(elevation);
  } catch (const c10::Error& error) {
    return absl::InvalidArgumentError(
        absl::StrCat("stage 1 failed: ", error.what_without_backtrace()));
  }
  return out;
}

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
      const Stage1Logits logits = net->forward(train.features.index_select(0, rows));
      return torch::cross_entropy_loss(logits.azimuth, train.azimuth.index_select(0, rows)) +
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
