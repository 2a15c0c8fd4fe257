#pragma once

// Frozen mid-level feature extractors: an encoder maps object crops (N×3×S×S,
// RGB in [−1, 1], from CropObject) to feature maps N×8×16×16, as the
// Taskonomy encoders do. Backends:
//   - "torchscript": a TorchScript module file, e.g. a Taskonomy encoder
//     exported by scripts/export_taskonomy_encoders.py;
//   - "own": dmask's own encoders, trained by `dmask train-midlevel`
//     (midlevel/own_encoder.h), recognised by the PATH.json beside them.
// Create() loads and probes the module (a zero batch must give float
// N×8×16×16), so a bad file fails there with its name, never later.
// Extract() is thread safe; libtorch's exceptions never leave this module.

#include <memory>
#include <opencv2/core.hpp>
#include <string>

#include "absl/status/statusor.h"
#include "midlevel/options.h"
#include "torch/types.h"

namespace dmask {

// The paper's feature shape per encoder.
constexpr int kFeatureChannels = 8;
constexpr int kFeatureSide = 16;
constexpr int kTaskonomyInputSize = 256;

// Copies a float crop (S×S with C channels: CropObject's RGB, a proxy
// target) into `out`, a contiguous float C×S×S tensor (channels first, as the
// encoders take them).
void CropToChannels(const cv::Mat& crop, const torch::Tensor& out);

class FeatureExtractor {
 public:
  virtual ~FeatureExtractor() = default;

  static absl::StatusOr<std::unique_ptr<FeatureExtractor>> Create(const EncoderSpec& spec);

  // The spec as loaded: input_size is the one the encoder takes.
  const EncoderSpec& spec() const { return spec_; }

  // `crops`: float N×3×S×S (N ≥ 1). Returns float N×8×16×16 on the CPU;
  // the input and the output are checked against the contract.
  absl::StatusOr<torch::Tensor> Extract(const torch::Tensor& crops) const;

 protected:
  explicit FeatureExtractor(EncoderSpec spec) : spec_(std::move(spec)) {}

  // The backend's forward pass on checked input; may throw libtorch's errors.
  virtual absl::StatusOr<torch::Tensor> Forward(const torch::Tensor& crops) const = 0;

 private:
  EncoderSpec spec_;
};

}  // namespace dmask
