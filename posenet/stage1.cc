#include "posenet/stage1.h"

#include <algorithm>
#include <vector>

#include "absl/strings/str_cat.h"
#include "midlevel/torch_file.h"
#include "posenet/model_files.h"
#include "util/status.h"

namespace dmask {

absl::StatusOr<PoseSamples> LoadStage1Samples(const PoseNetConfig& net, const std::string& dataset,
                                              const std::string& annotations,
                                              const std::string& features, int threads) {
  absl::StatusOr<PoseSamples> samples =
      net.input == "rgb"
          ? LoadRgbPoseSamples(dataset, annotations, net.grid, kRgbInputSize, threads)
          : LoadPoseSamples(dataset, annotations, features, net.grid);
  if (samples.ok() && samples->mirrored) {
    return absl::InvalidArgumentError(absl::StrCat(
        features, " is of mirrored crops (dmask features without --mirror makes the plain one)"));
  }
  if (samples.ok() && net.mask_side != 0) {
    DMASK_RETURN_IF_ERROR(LoadSampleMasks(dataset, annotations, net.mask_side, threads, &*samples,
                                          &samples->stage1_masks));
  }
  return samples;
}

absl::StatusOr<PoseSamples> MirroredStage1Samples(const PoseNetConfig& net,
                                                  const PoseSamples& plain,
                                                  const std::string& dataset,
                                                  const std::string& annotations,
                                                  const std::string& mirror_features) {
  DMASK_RETURN_IF_ERROR(CheckMirrorInput(net.input, /*mirror=*/true, mirror_features));
  if (net.input == "rgb") {
    PoseSamples mirrored = plain;
    mirrored.mirrored = true;
    mirrored.features = plain.features.flip({3});
    if (plain.stage1_masks.defined()) mirrored.stage1_masks = plain.stage1_masks.flip({3});
    return mirrored;
  }
  DMASK_ASSIGN_OR_RETURN(PoseSamples mirrored,
                         LoadPoseSamples(dataset, annotations, mirror_features, net.grid));
  if (!mirrored.mirrored) {
    return absl::InvalidArgumentError(absl::StrCat(
        mirror_features, " is not of mirrored crops (dmask features --mirror makes one)"));
  }
  if (plain.stage1_masks.defined()) mirrored.stage1_masks = plain.stage1_masks.flip({3});
  return mirrored;
}

absl::StatusOr<Stage1Net> LoadStage1(const std::string& model_dir, PoseNetConfig* config) {
  const std::string json_path = model_dir + "/stage1.json";
  DMASK_ASSIGN_OR_RETURN(const nlohmann::json json, internal::ReadJsonObject(json_path));
  if (json.value("kind", "") != internal::kStage1Kind ||
      json.value("version", 0) != internal::kModelVersion || !json.contains("net") ||
      !json["net"].is_object()) {
    return absl::InvalidArgumentError(
        absl::StrCat(json_path, " is not a stage-1 model of this dmask (kind, version)"));
  }
  *config = internal::NetFromJson(json["net"]);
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
  const int mask_side = net->config.mask_side;
  if (mask_side != 0 &&
      (!samples.stage1_masks.defined() || samples.stage1_masks.size(2) != mask_side)) {
    return absl::InvalidArgumentError(
        absl::StrCat("stage 1 reads the object's mask at ", mask_side, "x", mask_side));
  }
  Stage1Predictions out;
  try {
    torch::NoGradGuard no_grad;
    net->eval();
    std::vector<torch::Tensor> azimuth, elevation;
    for (int64_t first = 0; first < samples.size(); first += batch) {
      const int64_t n = std::min<int64_t>(batch, samples.size() - first);
      const Stage1Logits logits =
          net->forward(samples.features.slice(0, first, first + n),
                       MaskRows(samples.stage1_masks, torch::arange(first, first + n)));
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

torch::Tensor MirroredAzimuthBins(const torch::Tensor& bins, int64_t azimuth_bins) {
  return (azimuth_bins - bins) % azimuth_bins;
}

Stage1Predictions AverageMirrored(const Stage1Predictions& plain,
                                  const Stage1Predictions& mirrored) {
  const int64_t bins = mirrored.azimuth.size(1);
  const torch::Tensor same_view = MirroredAzimuthBins(torch::arange(bins), bins);
  Stage1Predictions out;
  out.azimuth = 0.5 * (plain.azimuth + mirrored.azimuth.index_select(1, same_view));
  out.elevation = 0.5 * (plain.elevation + mirrored.elevation);
  return out;
}

}  // namespace dmask
