#include "pose/pose_net.h"

#include "absl/strings/str_cat.h"

namespace dmask {
namespace {

namespace nn = torch::nn;

// The paper's upsampling: three stride-2 transposed convolutions, 16 → 128.
nn::Sequential PaperTrunk(const PoseNetConfig& config) {
  nn::Sequential trunk;
  int channels = config.input_channels;
  for (const int out : {16, 8, 8}) {
    trunk->push_back(nn::ConvTranspose2d(
        nn::ConvTranspose2dOptions(channels, out, 4).stride(2).padding(1).bias(false)));
    trunk->push_back(nn::BatchNorm2d(out));
    trunk->push_back(nn::ReLU());
    channels = out;
  }
  // 8×128×128 → 16×63×63.
  trunk->push_back(nn::Conv2d(nn::Conv2dOptions(channels, 16, 3).stride(2).bias(false)));
  trunk->push_back(nn::BatchNorm2d(16));
  trunk->push_back(nn::ReLU());
  trunk->push_back(nn::Flatten());
  return trunk;
}

constexpr int kPaperFlat = 16 * 63 * 63;

nn::Sequential CompactTrunk(const PoseNetConfig& config) {
  nn::Sequential trunk;
  trunk->push_back(
      nn::Conv2d(nn::Conv2dOptions(config.input_channels, 32, 3).padding(1).bias(false)));
  trunk->push_back(nn::BatchNorm2d(32));
  trunk->push_back(nn::ReLU());
  trunk->push_back(nn::Conv2d(nn::Conv2dOptions(32, 32, 3).stride(2).padding(1).bias(false)));
  trunk->push_back(nn::BatchNorm2d(32));
  trunk->push_back(nn::ReLU());
  trunk->push_back(nn::Flatten());
  return trunk;
}

constexpr int kCompactFlat = 32 * 8 * 8;

}  // namespace

absl::Status PoseNetConfig::Check() const {
  if (variant != "paper" && variant != "compact") {
    return absl::InvalidArgumentError(
        absl::StrCat("variant: unknown '", variant, "' (paper or compact)"));
  }
  if (input_channels < 1 || input_channels > 256) {
    return absl::InvalidArgumentError(
        absl::StrCat("input channels must be in 1..256, got ", input_channels));
  }
  if (azimuth_bins < 1 || azimuth_bins > 360 || elevation_bins < 1 || elevation_bins > 90) {
    return absl::InvalidArgumentError("bins: azimuth in 1..360, elevation in 1..90");
  }
  if (!(dropout >= 0 && dropout < 1)) {
    return absl::InvalidArgumentError(absl::StrCat("dropout must be in [0, 1), got ", dropout));
  }
  return absl::OkStatus();
}

Stage1NetImpl::Stage1NetImpl(PoseNetConfig net_config) : config(std::move(net_config)) {
  const bool paper = config.variant == "paper";
  trunk = register_module("trunk", paper ? PaperTrunk(config) : CompactTrunk(config));
  nn::Sequential stack;
  int width = paper ? kPaperFlat : kCompactFlat;
  bool first = true;
  for (const int out : {512, 256, 128}) {
    if (!first) stack->push_back(nn::Dropout(config.dropout));
    stack->push_back(nn::Linear(nn::LinearOptions(width, out).bias(false)));
    stack->push_back(nn::BatchNorm1d(out));
    stack->push_back(nn::ReLU());
    width = out;
    first = false;
  }
  stack->push_back(nn::Dropout(config.dropout));
  fully_connected = register_module("fully_connected", stack);
  azimuth_head = register_module("azimuth_head", nn::Linear(width, config.azimuth_bins));
  elevation_head = register_module("elevation_head", nn::Linear(width, config.elevation_bins));
}

Stage1Logits Stage1NetImpl::forward(const torch::Tensor& features) {
  const torch::Tensor embedding = fully_connected->forward(trunk->forward(features));
  return {azimuth_head->forward(embedding), elevation_head->forward(embedding)};
}

}  // namespace dmask
