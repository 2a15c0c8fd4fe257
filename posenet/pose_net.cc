#include "posenet/pose_net.h"

#include "absl/strings/str_cat.h"
#include "midlevel/feature_extractor.h"
#include "util/status.h"

namespace dmask {
namespace {

namespace nn = torch::nn;

// 512 → 256 → 128 with batch norm and ReLU, dropout before the second and
// third layers and after the last.
nn::Sequential FullyConnectedStack(int width, double dropout) {
  nn::Sequential stack;
  bool first = true;
  for (const int out : {512, 256, 128}) {
    if (!first) stack->push_back(nn::Dropout(dropout));
    stack->push_back(nn::Linear(nn::LinearOptions(width, out).bias(false)));
    stack->push_back(nn::BatchNorm1d(out));
    stack->push_back(nn::ReLU());
    width = out;
    first = false;
  }
  stack->push_back(nn::Dropout(dropout));
  return stack;
}

void AddConvolution(nn::Sequential& sequence, int in, int out, int stride, int padding) {
  sequence->push_back(
      nn::Conv2d(nn::Conv2dOptions(in, out, 3).stride(stride).padding(padding).bias(false)));
  sequence->push_back(nn::BatchNorm2d(out));
  sequence->push_back(nn::ReLU());
}

void AddUpsampling(nn::Sequential& sequence, int in, int out) {
  sequence->push_back(
      nn::ConvTranspose2d(nn::ConvTranspose2dOptions(in, out, 4).stride(2).padding(1).bias(false)));
  sequence->push_back(nn::BatchNorm2d(out));
  sequence->push_back(nn::ReLU());
}

// The paper's upsampling: three stride-2 transposed convolutions, 16 → 128.
nn::Sequential PaperTrunk(int channels) {
  nn::Sequential trunk;
  AddUpsampling(trunk, channels, 16);
  AddUpsampling(trunk, 16, 8);
  AddUpsampling(trunk, 8, 8);
  AddConvolution(trunk, 8, 16, 2, 0);  // 8×128×128 → 16×63×63
  trunk->push_back(nn::Flatten());
  return trunk;
}

constexpr int kPaperFlat = 16 * 63 * 63;

nn::Sequential CompactTrunk(int channels) {
  nn::Sequential trunk;
  AddConvolution(trunk, channels, 32, 1, 1);
  AddConvolution(trunk, 32, 32, 2, 1);
  trunk->push_back(nn::Flatten());
  return trunk;
}

constexpr int kCompactFlat = 32 * 8 * 8;

static_assert(PoseNetConfig::kMinMaskSide == kFeatureSide, "the mask's cells are the features'");

// The mask's channels: each feature cell's (mask_side / 16)² pixels.
int MaskChannels(const PoseNetConfig& config) {
  const int per_cell = config.mask_side / kFeatureSide;
  return per_cell * per_cell;
}

// What the trunk sees: the features (or the encoder's 8 channels), then the mask's.
int TrunkChannels(const PoseNetConfig& config) {
  return (config.input == "rgb" ? kFeatureChannels : config.input_channels) + MaskChannels(config);
}

}  // namespace

Stage1NetImpl::Stage1NetImpl(PoseNetConfig net_config) : config(std::move(net_config)) {
  const bool paper = config.variant == "paper";
  if (config.input == "rgb") {
    rgb_encoder = register_module("rgb_encoder", OwnEncoder(RgbEncoderConfig(config)));
  }
  const int channels = TrunkChannels(config);
  trunk = register_module("trunk", paper ? PaperTrunk(channels) : CompactTrunk(channels));
  fully_connected = register_module(
      "fully_connected", FullyConnectedStack(paper ? kPaperFlat : kCompactFlat, config.dropout));
  azimuth_head = register_module("azimuth_head", nn::Linear(128, config.grid.azimuth_bins));
  elevation_head = register_module("elevation_head", nn::Linear(128, config.grid.elevation_bins));
}

Stage1Logits Stage1NetImpl::forward(const torch::Tensor& features, const torch::Tensor& masks) {
  torch::Tensor input = rgb_encoder ? rgb_encoder->forward(features) : features;
  if (config.mask_side != 0) {
    TORCH_CHECK(masks.defined() && masks.size(2) == config.mask_side, "stage 1 reads the mask at ",
                config.mask_side, "x", config.mask_side);
    // In [−1, 1], as the features are.
    const torch::Tensor cells = torch::pixel_unshuffle(masks, config.mask_side / kFeatureSide);
    input = torch::cat({input, cells * 2 - 1}, 1);
  }
  const torch::Tensor embedding = fully_connected->forward(trunk->forward(input));
  return {azimuth_head->forward(embedding), elevation_head->forward(embedding)};
}

Stage2NetImpl::Stage2NetImpl(PoseNetConfig net_config) : config(std::move(net_config)) {
  const bool paper = config.variant == "paper";
  nn::Sequential up;
  nn::Sequential compare;
  if (paper) {
    AddUpsampling(up, config.input_channels, 16);
    AddUpsampling(up, 16, 8);
    AddUpsampling(up, 8, 8);
    AddConvolution(compare, 8 + 1, 16, 2, 0);  // → 16×63×63
  } else {
    AddUpsampling(up, config.input_channels, 16);  // → 16×32×32
    AddConvolution(compare, 16 + 1, 32, 1, 1);
    AddConvolution(compare, 32, 32, 2, 1);
    AddConvolution(compare, 32, 32, 2, 1);  // → 32×8×8
  }
  compare->push_back(nn::Flatten());
  upsample = register_module("upsample", up);
  comparison = register_module("comparison", compare);
  fully_connected = register_module(
      "fully_connected", FullyConnectedStack(paper ? kPaperFlat : kCompactFlat, config.dropout));
  head = register_module("head", nn::Linear(128, 1));
}

torch::Tensor Stage2NetImpl::forward(const torch::Tensor& features, const torch::Tensor& mask,
                                     const torch::Tensor& dmask) {
  const torch::Tensor masked = upsample->forward(features) * mask;
  return head
      ->forward(fully_connected->forward(comparison->forward(torch::cat({masked, dmask}, 1))))
      .squeeze(1);
}

}  // namespace dmask
