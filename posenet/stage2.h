#pragma once

// Stage 2 of the paper's pose model at inference, and the two-stage answer
// (training is posenet/training.h). Stage 1's most
// probable azimuth bins are the candidates (3 by default), each shown as the
// CAD model's D-mask at that azimuth bin and stage 1's elevation bin; stage 2
// says for each whether it is the object's pose, and the answer is
//   accepted (the paper's):  argmax_i Ŷ_i·P(i), Ŷ_i = [σ(logit_i) > 0.5],
//                            stage 1's top bin when no candidate is accepted;
//   soft:                    argmax_i σ(logit_i)·P(i).
//
// A model folder's stage2.pt comes with stage2.json, which names the stage 1
// it was trained on: a stage 2 whose stage 1 has changed since is refused.

#include <string>

#include "absl/status/statusor.h"
#include "posenet/dmask_bank.h"
#include "posenet/pose_data.h"
#include "posenet/pose_net.h"
#include "posenet/stage1.h"

namespace dmask {

enum class CandidateRule { kAccepted, kSoft };
const char* CandidateRuleName(CandidateRule rule);  // "accepted", "soft"
// The rule two-stage answers use unless told (chosen by measurement:
// bench/RESULTS.md, "Two-stage pose").
constexpr CandidateRule kDefaultCandidateRule = CandidateRule::kSoft;

// Loads stage2.pt of a model folder, in eval mode, after checking that it was
// trained on the folder's stage 1. `candidates` gets its candidate count.
absl::StatusOr<Stage2Net> LoadStage2(const std::string& model_dir, int* candidates);

struct TwoStagePredictions {
  torch::Tensor candidates;     // N×k long: stage 1's most probable azimuth bins, best first
  torch::Tensor probabilities;  // N×k: their stage-1 probabilities
  torch::Tensor scores;         // N×k: stage 2's σ(logit)
  torch::Tensor elevation;      // N long: stage 1's elevation bin (the D-masks')

  // N long: the azimuth bin each sample's answer takes.
  torch::Tensor Choose(CandidateRule rule) const;
};

// `samples` need their masks (LoadSampleMasks at the bank's side);
// `model_rows` (N long) picks each sample's CAD model in `bank`.
absl::StatusOr<TwoStagePredictions> PredictTwoStage(Stage2Net& net, const Stage1Predictions& stage1,
                                                    const PoseSamples& samples,
                                                    const DMaskBank& bank,
                                                    const torch::Tensor& model_rows, int candidates,
                                                    int batch = 256);

namespace internal {

// Every sample's k most probable azimuth bins with their probabilities, and
// the most probable elevation bin: `out`'s candidates, probabilities and
// elevation.
void TopCandidates(const Stage1Predictions& stage1, int k, TwoStagePredictions* out);

}  // namespace internal
}  // namespace dmask
