#include "posenet/options.h"

#include <utility>

#include "absl/strings/str_cat.h"
#include "midlevel/options.h"
#include "util/status.h"

namespace dmask {

absl::Status PoseNetConfig::Check() const {
  if (input != "features" && input != "rgb") {
    return absl::InvalidArgumentError(
        absl::StrCat("input: unknown '", input, "' (features or rgb)"));
  }
  if (input == "rgb" && input_channels != kRgbChannels) {
    return absl::InvalidArgumentError(absl::StrCat("rgb input has ", kRgbChannels, " channels"));
  }
  if (variant != "paper" && variant != "compact") {
    return absl::InvalidArgumentError(
        absl::StrCat("variant: unknown '", variant, "' (paper or compact)"));
  }
  if (input_channels < 1 || input_channels > kMaxInputChannels) {
    return absl::InvalidArgumentError(
        absl::StrCat("input channels must be in 1..", kMaxInputChannels, ", got ", input_channels));
  }
  DMASK_RETURN_IF_ERROR(grid.Check());
  if (!(dropout >= 0 && dropout < 1)) {
    return absl::InvalidArgumentError(absl::StrCat("dropout must be in [0, 1), got ", dropout));
  }
  if (rgb_blocks != 0 && input != "rgb") {
    return absl::InvalidArgumentError("rgb blocks are for rgb input only");
  }
  if (absl::Status status = RgbEncoderConfig(*this).Check(); !status.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("rgb encoder: ", status.message()));
  }
  if (mask_side != 0 && (mask_side < kMinMaskSide || mask_side > kMaxMaskSide ||
                         (mask_side & (mask_side - 1)) != 0)) {
    return absl::InvalidArgumentError(absl::StrCat("mask side must be 0 or a power of two in ",
                                                   kMinMaskSide, "..", kMaxMaskSide, ", got ",
                                                   mask_side));
  }
  return absl::OkStatus();
}

OwnEncoderConfig RgbEncoderConfig(const PoseNetConfig& config) {
  OwnEncoderConfig encoder;
  encoder.input_size = kRgbInputSize;
  encoder.blocks = config.rgb_blocks;
  return encoder;
}

int Stage2Side(const PoseNetConfig& config) { return config.variant == "paper" ? 128 : 32; }

absl::Status PoseSchedule::Check() const {
  if (epochs < 1 || epochs > kMaxEpochs) {
    return absl::InvalidArgumentError(absl::StrCat("epochs must be in 1..", kMaxEpochs));
  }
  if (batch < kMinBatch || batch > kMaxBatch) {
    return absl::InvalidArgumentError(
        absl::StrCat("batch must be in ", kMinBatch, "..", kMaxBatch));
  }
  if (!(learning_rate > 0 && learning_rate < 1)) {
    return absl::InvalidArgumentError("learning rate must be in (0, 1)");
  }
  if (decay_every < 1 || !(decay > 0 && decay <= 1)) {
    return absl::InvalidArgumentError("decay: every ≥ 1 epochs, factor in (0, 1]");
  }
  if (patience < 1) return absl::InvalidArgumentError("patience must be ≥ 1");
  return absl::OkStatus();
}

absl::Status CheckMirrorInput(const std::string& input, bool mirror,
                              const std::string& mirror_features) {
  if (input != "features") {
    if (mirror_features.empty()) return absl::OkStatus();
    return absl::InvalidArgumentError(
        absl::StrCat("--mirror-features needs a stage 1 on features (this one reads ", input,
                     ", whose crops --mirror flips)"));
  }
  if (mirror && mirror_features.empty()) {
    return absl::InvalidArgumentError(
        "mirroring a stage 1 on features needs --mirror-features FILE (dmask features --mirror)");
  }
  if (!mirror && !mirror_features.empty()) {
    return absl::InvalidArgumentError("mirror_features is given, but mirror is off");
  }
  return absl::OkStatus();
}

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
  return CheckMirrorInput(net.input, mirror, mirror_features);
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
  if (candidates < kMinCandidates || candidates > kMaxCandidates) {
    return absl::InvalidArgumentError(
        absl::StrCat("candidates must be in ", kMinCandidates, "..", kMaxCandidates));
  }
  DMASK_RETURN_IF_ERROR(schedule.Check());
  if (!(dropout >= 0 && dropout < 1)) {
    return absl::InvalidArgumentError("dropout must be in [0, 1)");
  }
  return absl::OkStatus();
}

absl::Status PoseEvalOptions::Check() const {
  for (const auto& [value, flag] :
       {std::pair{&dataset, "--dataset DIR"}, {&model, "--model DIR"}}) {
    if (value->empty()) return absl::InvalidArgumentError(absl::StrCat("eval needs ", flag));
  }
  if (cad != "retrieved" && cad != "annotated") {
    return absl::InvalidArgumentError(
        absl::StrCat("--cad: unknown '", cad, "' (retrieved or annotated)"));
  }
  if (refine && cache.empty()) return absl::InvalidArgumentError("--refine needs --cache FILE");
  return absl::OkStatus();
}

}  // namespace dmask
