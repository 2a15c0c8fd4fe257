#pragma once

// `dmask train-midlevel`: one of dmask's own encoders (midlevel/own_encoder.h)
// trained on a synthetic dataset's proxy targets with the decoder beside it,
// L1 loss, Adam; the encoder of the epoch with the lowest validation loss is
// kept. Deterministic for a seed and thread count. A checkpoint after every
// epoch (OUT.encoder-E, OUT.decoder-E, OUT.optimizer-E, then
// OUT.checkpoint.json naming the epoch, written last): the same command run
// again resumes from it and ends with the same bytes as an uninterrupted run;
// with more --epochs it continues a finished run. A checkpoint of other
// options, or of more epochs than --epochs, is refused (FAILED_PRECONDITION).

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "midlevel/options.h"
#include "torch/types.h"

namespace dmask {

struct MidlevelTrainingSummary {
  std::vector<double> train_loss, validation_loss;  // per epoch, L1 on [−1, 1]
  int64_t train_images = 0, validation_images = 0;
  double seconds = 0;
  bool resumed = false;  // the run went on from a checkpoint
};

absl::StatusOr<MidlevelTrainingSummary> TrainMidlevelEncoder(
    const MidlevelTrainingOptions& options);

// N×C×S×S targets of `task` as the mirrored crops show them (mirror
// augmentation): flipped along the width, MirrorNegatedChannels
// (midlevel/proxy_tasks.h) negated. Pixels no surface was hit at (every
// channel −1: docs/datasets.md) stay as they are.
torch::Tensor MirrorProxyTargets(const std::string& task, const torch::Tensor& targets);

}  // namespace dmask
