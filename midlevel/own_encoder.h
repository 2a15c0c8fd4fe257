#pragma once

// dmask's own mid-level encoders, trained the Taskonomy way: an encoder
// (RGB object crop → 8×16×16) with a decoder used only while training
// (→ the proxy task's image, from a synthetic dataset's targets:
// midlevel/proxy_tasks.h), no pose labels; frozen afterwards. Saved as
// libtorch archives PATH (encoder) and PATH.decoder (kept to measure the
// proxy task) with PATH.json beside them (the config and loss curves);
// FeatureExtractor::Create loads PATH as the "own" backend.

#include <cstdint>
#include <string>

#include "absl/status/statusor.h"
#include "torch/nn.h"

namespace dmask {

struct OwnEncoderConfig {
  std::string task = "normal";  // one of ProxyTasks()
  // S, a power of two ≥ 32; 64 by measurement on 2 CPU cores (bench/RESULTS.md,
  // "Mid-level encoders"): better held-out normals than 128 at equal epochs,
  // at a third of the training time.
  int input_size = 64;
  int width = 32;  // channels of the first layer; doubled at each stride

  absl::Status Check() const;
  int target_channels() const;  // of the task's target image
};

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

struct MidlevelTrainingOptions {
  OwnEncoderConfig encoder;
  std::string dataset;      // a synthetic dataset root (made by dmask synth)
  std::string annotations;  // default: DATASET/pix3d.json; or a split file
  std::string out;          // the encoder archive; OUT.json is written beside it
  int epochs = 10;
  int batch = 16;
  double learning_rate = 1e-3;
  double validation = 0.1;  // share of images held out for the validation loss
  uint64_t seed = 1;
  int threads = 0;  // 0: all cores
  bool progress = true;

  absl::Status Check() const;
};

struct MidlevelTrainingSummary {
  std::vector<double> train_loss, validation_loss;  // per epoch, L1 on [−1, 1]
  int64_t train_images = 0, validation_images = 0;
  double seconds = 0;
};

// Trains encoder + decoder on the proxy task; keeps the encoder of the epoch
// with the lowest validation loss. Deterministic for a seed and thread count.
absl::StatusOr<MidlevelTrainingSummary> TrainMidlevelEncoder(
    const MidlevelTrainingOptions& options);

// Loads an encoder written by TrainMidlevelEncoder (PATH and PATH.json), in
// eval mode.
absl::StatusOr<OwnEncoder> LoadOwnEncoder(const std::string& path, OwnEncoderConfig* config);

// Loads the decoder trained with it (PATH.decoder), in eval mode.
absl::StatusOr<ProxyDecoder> LoadProxyDecoder(const std::string& path,
                                              const OwnEncoderConfig& config);

// Whether PATH.json says PATH is one of dmask's own encoders.
bool IsOwnEncoder(const std::string& path);

}  // namespace dmask
