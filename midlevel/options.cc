#include "midlevel/options.h"

#include "absl/strings/str_cat.h"
#include "midlevel/proxy_tasks.h"
#include "util/check.h"
#include "util/status.h"

namespace dmask {

absl::Status EncoderSpec::Check() const {
  if (task.empty()) return absl::InvalidArgumentError("an encoder needs a task name");
  if (path.empty()) {
    return absl::InvalidArgumentError(absl::StrCat("encoder '", task, "' needs a file"));
  }
  if (input_size != 0 && (input_size < kMinInputSize || input_size > kMaxInputSize)) {
    return absl::InvalidArgumentError(
        absl::StrCat("encoder '", task, "': input size must be 0 (its own) or in ", kMinInputSize,
                     "..", kMaxInputSize, ", got ", input_size));
  }
  return absl::OkStatus();
}

absl::StatusOr<EncoderSpec> ParseEncoderFlag(const std::string& flag) {
  const size_t equals = flag.find('=');
  if (equals == std::string::npos || equals == 0 || equals + 1 == flag.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat("--encoder takes TASK=PATH (normal=enc.pt), got '", flag, "'"));
  }
  EncoderSpec spec;
  spec.task = flag.substr(0, equals);
  spec.path = flag.substr(equals + 1);
  return spec;
}

absl::Status OwnEncoderConfig::Check() const {
  DMASK_RETURN_IF_ERROR(ProxyTaskChannels(task).status());
  if (input_size < kMinInputSize || input_size > kMaxInputSize ||
      (input_size & (input_size - 1)) != 0) {
    return absl::InvalidArgumentError(absl::StrCat("input size must be a power of two in ",
                                                   kMinInputSize, "..", kMaxInputSize, ", got ",
                                                   input_size));
  }
  if (width < kMinWidth || width > kMaxWidth) {
    return absl::InvalidArgumentError(
        absl::StrCat("width must be in ", kMinWidth, "..", kMaxWidth, ", got ", width));
  }
  if (blocks < 0 || blocks > kMaxBlocks) {
    return absl::InvalidArgumentError(
        absl::StrCat("blocks must be in 0..", kMaxBlocks, ", got ", blocks));
  }
  return absl::OkStatus();
}

int OwnEncoderConfig::target_channels() const {
  const absl::StatusOr<int> channels = ProxyTaskChannels(task);
  DMASK_CHECK(channels.ok());  // Check() first
  return *channels;
}

absl::Status FeatureComputeOptions::Check() const {
  if (encoders.empty()) return absl::InvalidArgumentError("features need at least one --encoder");
  if (batch < 1 || batch > kMaxBatch) {
    return absl::InvalidArgumentError(absl::StrCat("batch must be in 1..", kMaxBatch));
  }
  ObjectCropOptions crop;
  crop.margin = margin;
  return crop.Check();
}

absl::Status MidlevelTrainingOptions::Check() const {
  DMASK_RETURN_IF_ERROR(encoder.Check());
  if (dataset.empty()) return absl::InvalidArgumentError("training needs --dataset DIR");
  if (out.empty()) return absl::InvalidArgumentError("training needs --out PATH");
  if (epochs < 1 || epochs > kMaxEpochs) {
    return absl::InvalidArgumentError(absl::StrCat("epochs must be in 1..", kMaxEpochs));
  }
  if (batch < 1 || batch > kMaxBatch) {
    return absl::InvalidArgumentError(absl::StrCat("batch must be in 1..", kMaxBatch));
  }
  if (!(learning_rate > 0 && learning_rate < 1)) {
    return absl::InvalidArgumentError("learning rate must be in (0, 1)");
  }
  if (!(validation > 0 && validation < 1)) {
    return absl::InvalidArgumentError("validation share must be in (0, 1)");
  }
  if (!(object_weight >= 0 && object_weight <= kMaxObjectWeight)) {
    return absl::InvalidArgumentError(
        absl::StrCat("object weight must be in 0..", kMaxObjectWeight, ", got ", object_weight));
  }
  return absl::OkStatus();
}

absl::Status ProxyEvalOptions::Check() const {
  if (encoder.empty()) return absl::InvalidArgumentError("evaluation needs --encoder PATH");
  if (dataset.empty()) return absl::InvalidArgumentError("evaluation needs --dataset DIR");
  if (eval_size < kMinEvalSize || eval_size > kMaxEvalSize) {
    return absl::InvalidArgumentError(absl::StrCat("eval size must be in ", kMinEvalSize, "..",
                                                   kMaxEvalSize, ", got ", eval_size));
  }
  if (limit < 0) return absl::InvalidArgumentError("limit must be ≥ 0");
  if (pictures < 0 || pictures > kMaxPictures) {
    return absl::InvalidArgumentError(absl::StrCat("pictures must be in 0..", kMaxPictures));
  }
  if (batch < 1 || batch > kMaxBatch) {
    return absl::InvalidArgumentError(absl::StrCat("batch must be in 1..", kMaxBatch));
  }
  return absl::OkStatus();
}

}  // namespace dmask
