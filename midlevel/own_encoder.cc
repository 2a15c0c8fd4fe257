#include "midlevel/own_encoder.h"

#include <torch/serialize.h>

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "midlevel/feature_extractor.h"
#include "midlevel/torch_file.h"
#include "util/file.h"
#include "util/status.h"

namespace dmask {
namespace {

// Version 2: batch normalization after every hidden convolution. Version 3:
// residual blocks at the feature resolution (`blocks`; a version-2 file has
// none and loads as 0).
constexpr int kConfigVersion = 3;
constexpr int kOldestConfigVersion = 2;

int Strides(const OwnEncoderConfig& config) {
  return static_cast<int>(std::lround(std::log2(config.input_size / kFeatureSide)));
}

int WidthAt(const OwnEncoderConfig& config, int level) { return config.width << level; }

// Two dilated 3×3 convolutions with batch norm, added to the input, then
// ReLU. Dilation 2^(i+1) for block i, at most 8: two blocks widen what a
// 16×16 cell sees by 12 cells either way, to the whole crop (the plain
// stack sees 19 of 64 input pixels).
struct ResidualBlockImpl : torch::nn::Module {
  ResidualBlockImpl(int channels, int dilation) {
    const auto conv = [&] {
      return torch::nn::Conv2d(torch::nn::Conv2dOptions(channels, channels, 3)
                                   .padding(dilation)
                                   .dilation(dilation)
                                   .bias(false));
    };
    body = register_module(
        "body", torch::nn::Sequential(conv(), torch::nn::BatchNorm2d(channels), torch::nn::ReLU(),
                                      conv(), torch::nn::BatchNorm2d(channels)));
  }
  torch::Tensor forward(const torch::Tensor& x) { return torch::relu(x + body->forward(x)); }
  torch::nn::Sequential body{nullptr};
};
TORCH_MODULE(ResidualBlock);

}  // namespace

nlohmann::json OwnEncoderConfigJson(const OwnEncoderConfig& config) {
  return {{"kind", "dmask-encoder"}, {"version", kConfigVersion},
          {"task", config.task},     {"input_size", config.input_size},
          {"width", config.width},   {"blocks", config.blocks}};
}

OwnEncoderImpl::OwnEncoderImpl(const OwnEncoderConfig& config) {
  torch::nn::Sequential stack;
  int channels = 3;
  for (int level = 0; level < Strides(config); ++level) {
    const int out = WidthAt(config, level);
    stack->push_back(torch::nn::Conv2d(
        torch::nn::Conv2dOptions(channels, out, 3).stride(2).padding(1).bias(false)));
    stack->push_back(torch::nn::BatchNorm2d(out));
    stack->push_back(torch::nn::ReLU());
    stack->push_back(
        torch::nn::Conv2d(torch::nn::Conv2dOptions(out, out, 3).padding(1).bias(false)));
    stack->push_back(torch::nn::BatchNorm2d(out));
    stack->push_back(torch::nn::ReLU());
    channels = out;
  }
  for (int block = 0; block < config.blocks; ++block) {
    stack->push_back(ResidualBlock(channels, std::min(2 << block, 8)));
  }
  stack->push_back(torch::nn::Conv2d(torch::nn::Conv2dOptions(channels, kFeatureChannels, 1)));
  stack->push_back(torch::nn::Tanh());
  layers = register_module("layers", stack);
}

torch::Tensor OwnEncoderImpl::forward(const torch::Tensor& crops) { return layers->forward(crops); }

ProxyDecoderImpl::ProxyDecoderImpl(const OwnEncoderConfig& config) {
  torch::nn::Sequential stack;
  int channels = WidthAt(config, Strides(config) - 1);
  stack->push_back(torch::nn::Conv2d(
      torch::nn::Conv2dOptions(kFeatureChannels, channels, 3).padding(1).bias(false)));
  stack->push_back(torch::nn::BatchNorm2d(channels));
  stack->push_back(torch::nn::ReLU());
  for (int level = Strides(config) - 1; level >= 0; --level) {
    const int out = level > 0 ? WidthAt(config, level - 1) : config.width;
    stack->push_back(torch::nn::Upsample(torch::nn::UpsampleOptions()
                                             .scale_factor(std::vector<double>{2, 2})
                                             .mode(torch::kNearest)));
    stack->push_back(
        torch::nn::Conv2d(torch::nn::Conv2dOptions(channels, out, 3).padding(1).bias(false)));
    stack->push_back(torch::nn::BatchNorm2d(out));
    stack->push_back(torch::nn::ReLU());
    channels = out;
  }
  stack->push_back(torch::nn::Conv2d(
      torch::nn::Conv2dOptions(channels, config.target_channels(), 3).padding(1)));
  stack->push_back(torch::nn::Tanh());
  layers = register_module("layers", stack);
}

torch::Tensor ProxyDecoderImpl::forward(const torch::Tensor& features) {
  return layers->forward(features);
}

bool IsOwnEncoder(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFile(path + ".json", 1 << 20);
  if (!text.ok()) return false;
  const nlohmann::json json = nlohmann::json::parse(*text, nullptr, false);
  return json.is_object() && json.value("kind", "") == "dmask-encoder";
}

absl::StatusOr<OwnEncoder> LoadOwnEncoder(const std::string& path, OwnEncoderConfig* config) {
  DMASK_ASSIGN_OR_RETURN(const std::string text, ReadFile(path + ".json", 1 << 20));
  const nlohmann::json json = nlohmann::json::parse(text, nullptr, false);
  if (!json.is_object() || json.value("kind", "") != "dmask-encoder") {
    return absl::InvalidArgumentError(absl::StrCat(path, ".json is not a dmask encoder config"));
  }
  const int version = json.value("version", 0);
  if (version < kOldestConfigVersion || version > kConfigVersion) {
    return absl::InvalidArgumentError(absl::StrCat(
        path, ".json: encoder version ", version, ", this dmask reads ", kOldestConfigVersion, "..",
        kConfigVersion, " (retrain it with dmask train-midlevel)"));
  }
  config->task = json.value("task", "");
  config->input_size = json.value("input_size", 0);
  config->width = json.value("width", 0);
  config->blocks = json.value("blocks", 0);
  if (absl::Status status = config->Check(); !status.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ".json: ", status.message()));
  }
  OwnEncoder encoder(*config);
  DMASK_RETURN_IF_ERROR(LoadTorch(encoder, path, "the encoder"));
  encoder->eval();
  return encoder;
}

absl::StatusOr<ProxyDecoder> LoadProxyDecoder(const std::string& path,
                                              const OwnEncoderConfig& config) {
  DMASK_RETURN_IF_ERROR(config.Check());
  ProxyDecoder decoder(config);
  const std::string file = path + ".decoder";
  if (!FileExists(file)) {
    return absl::NotFoundError(absl::StrCat(
        file,
        " is missing: the proxy decoder is written by dmask train-midlevel beside the encoder"));
  }
  DMASK_RETURN_IF_ERROR(LoadTorch(decoder, file, "the decoder"));
  decoder->eval();
  return decoder;
}

}  // namespace dmask
