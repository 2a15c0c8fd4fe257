#pragma once

// The paper's pose networks (Section III), in libtorch. Stage 1 reads the
// frozen mid-level features (C×16×16, C = 8 per encoder: 16 for normal +
// re-shading) and classifies the azimuth and elevation bins, one model for
// every category. Two variants:
//   paper    as the paper draws it: transposed convolutions up to 8×128×128,
//            a stride-2 3×3 convolution to 16×63×63, fully connected layers
//            63 504 → 512 → 256 → 128 with batch norm, ReLU and dropout, and
//            the two heads (about 33 M weights, almost all in the first layer);
//   compact  the same heads and fully connected stack on a small convolutional
//            trunk at the features' own 16×16 (about 1.2 M weights), for 2 CPU
//            cores.
// Stage 2 (below) scores candidate poses against their D-masks.
// `input` "rgb" puts a trainable encoder in front (the scratch baseline).
// With `mask_side`, stage 1 also reads the object's mask (posenet/options.h).
// Modules are not thread safe for training; eval-mode forward passes under
// torch::NoGradGuard may run concurrently.

#include <string>

#include "midlevel/own_encoder.h"
#include "posenet/options.h"
#include "torch/nn.h"

namespace dmask {

struct Stage1Logits {
  torch::Tensor azimuth;    // N×azimuth_bins
  torch::Tensor elevation;  // N×elevation_bins
};

struct Stage1NetImpl : torch::nn::Module {
  explicit Stage1NetImpl(PoseNetConfig net_config);
  // `features`: float N×C×16×16 (rgb: N×3×64×64 crops in [−1, 1]);
  // `masks`: float N×1×S×S in [0, 1] at S = config.mask_side, undefined when
  // it is 0.
  Stage1Logits forward(const torch::Tensor& features, const torch::Tensor& masks);

  PoseNetConfig config;
  OwnEncoder rgb_encoder{nullptr};       // rgb input only
  torch::nn::Sequential trunk{nullptr};  // features → flat embedding input
  torch::nn::Sequential fully_connected{nullptr};
  torch::nn::Linear azimuth_head{nullptr}, elevation_head{nullptr};
};
TORCH_MODULE(Stage1Net);

// Stage 2 looks at one candidate pose: the features upsampled (to 8×128×128
// in `paper`, 16×32×32 in `compact`), multiplied by the object's mask and
// stacked with the candidate's D-mask, both R×R in the feature crop's frame
// (R = Stage2Side(), posenet/options.h), then convolutions, the same fully
// connected stack and one logit: "this D-mask shows the object's pose".

struct Stage2NetImpl : torch::nn::Module {
  explicit Stage2NetImpl(PoseNetConfig net_config);
  // `features` N×C×16×16; `mask`, `dmask` N×1×R×R in [0, 1]. Returns N logits.
  torch::Tensor forward(const torch::Tensor& features, const torch::Tensor& mask,
                        const torch::Tensor& dmask);

  PoseNetConfig config;  // the bins are stage 1's; stage 2 has no heads per bin
  torch::nn::Sequential upsample{nullptr}, comparison{nullptr}, fully_connected{nullptr};
  torch::nn::Linear head{nullptr};
};
TORCH_MODULE(Stage2Net);

}  // namespace dmask
