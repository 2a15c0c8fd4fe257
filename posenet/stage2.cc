#include "posenet/stage2.h"

#include <algorithm>
#include <tuple>
#include <vector>

#include "absl/strings/str_cat.h"
#include "midlevel/torch_file.h"
#include "posenet/model_files.h"
#include "util/status.h"

namespace dmask {
namespace internal {

void TopCandidates(const Stage1Predictions& stage1, int k, TwoStagePredictions* out) {
  const auto top = stage1.azimuth.topk(std::min<int64_t>(k, stage1.azimuth.size(1)), 1);
  out->probabilities = std::get<0>(top).contiguous();
  out->candidates = std::get<1>(top).contiguous();
  out->elevation = stage1.elevation.argmax(1);
}

}  // namespace internal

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
  internal::TopCandidates(stage1, candidates, &out);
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
          samples.features.index_select(0, index), MaskRows(samples.masks, index),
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
  if (json.value("kind", "") != internal::kStage2Kind ||
      json.value("version", 0) != internal::kModelVersion) {
    return absl::InvalidArgumentError(
        absl::StrCat(json_path, " is not a stage-2 model of this dmask (kind, version)"));
  }
  DMASK_ASSIGN_OR_RETURN(const std::string stage1_hash, internal::Stage1Hash(model_dir));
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

}  // namespace dmask
