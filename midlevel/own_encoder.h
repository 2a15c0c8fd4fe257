#pragma once

// dmask's own mid-level encoders (their config: OwnEncoderConfig in
// midlevel/options.h), trained the Taskonomy way: an encoder
// (RGB object crop → 8×16×16) with a decoder used only while training
// (→ the proxy task's image, from a synthetic dataset's targets:
// midlevel/proxy_tasks.h), no pose labels; frozen afterwards. Saved as
// libtorch archives PATH (encoder) and PATH.decoder (kept to measure the
// proxy task) with PATH.json beside them (the config and loss curves);
// FeatureExtractor::Create loads PATH as the "own" backend.

#include <nlohmann/json.hpp>
#include <string>

#include "absl/status/statusor.h"
#include "midlevel/options.h"
#include "torch/nn.h"

namespace dmask {

// The config as PATH.json keeps it (kind, version, task, input size, width).
nlohmann::json OwnEncoderConfigJson(const OwnEncoderConfig& config);

// Conv stack S → 16×16×8: per stride a stride-2 and a plain 3×3 convolution,
// each with batch norm and ReLU; a 1×1 convolution and tanh at the end (as
// Taskonomy's features are bounded).
struct OwnEncoderImpl : torch::nn::Module {
  explicit OwnEncoderImpl(const OwnEncoderConfig& config);
  torch::Tensor forward(const torch::Tensor& crops);
  torch::nn::Sequential layers{nullptr};
};
TORCH_MODULE(OwnEncoder);

// 8×16×16 → target_channels × S × S, in [−1, 1].
struct ProxyDecoderImpl : torch::nn::Module {
  explicit ProxyDecoderImpl(const OwnEncoderConfig& config);
  torch::Tensor forward(const torch::Tensor& features);
  torch::nn::Sequential layers{nullptr};
};
TORCH_MODULE(ProxyDecoder);

// Loads an encoder written by TrainMidlevelEncoder (PATH and PATH.json;
// midlevel/encoder_training.h), in eval mode.
absl::StatusOr<OwnEncoder> LoadOwnEncoder(const std::string& path, OwnEncoderConfig* config);

// Loads the decoder trained with it (PATH.decoder), in eval mode.
absl::StatusOr<ProxyDecoder> LoadProxyDecoder(const std::string& path,
                                              const OwnEncoderConfig& config);

// Whether PATH.json says PATH is one of dmask's own encoders.
bool IsOwnEncoder(const std::string& path);

}  // namespace dmask
