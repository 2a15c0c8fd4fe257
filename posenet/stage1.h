#pragma once

// Stage 1 of the paper's pose model at inference: a trained folder's
// stage1.pt loaded, and the azimuth and elevation bins' probabilities for
// samples (posenet/pose_data.h). Training is posenet/training.h; scoring
// predictions against labels is posenet/accuracy.h.

#include <string>

#include "absl/status/statusor.h"
#include "posenet/options.h"
#include "posenet/pose_data.h"
#include "posenet/pose_net.h"

namespace dmask {

// The samples of a dataset as a stage 1 of `net` reads them: their features
// from `features`, or (rgb input) their RGB crops; with `net.mask_side`,
// their stage1_masks too. A file of mirrored crops (dmask features --mirror)
// is refused: its labels would be wrong.
absl::StatusOr<PoseSamples> LoadStage1Samples(const PoseNetConfig& net, const std::string& dataset,
                                              const std::string& annotations,
                                              const std::string& features, int threads);

// The same samples as their crops mirrored left-right show them, for mirror
// augmentation and test-time mirroring (AverageMirrored): `plain`
// (LoadStage1Samples of `net`, the same dataset and annotations) with its
// stage1_masks mirrored, and (features input) the features of
// `mirror_features`, which must be of mirrored crops, or (rgb input, no
// `mirror_features`) its crops flipped along their width.
absl::StatusOr<PoseSamples> MirroredStage1Samples(const PoseNetConfig& net,
                                                  const PoseSamples& plain,
                                                  const std::string& dataset,
                                                  const std::string& annotations,
                                                  const std::string& mirror_features);

// Loads stage1.pt of a model folder, in eval mode; `config` gets its config.
absl::StatusOr<Stage1Net> LoadStage1(const std::string& model_dir, PoseNetConfig* config);

// Stage 1's probabilities for every sample (softmax of the logits). A stage 1
// that reads the mask needs the samples' stage1_masks at its mask_side.
struct Stage1Predictions {
  torch::Tensor azimuth;    // N×azimuth_bins
  torch::Tensor elevation;  // N×elevation_bins
};
absl::StatusOr<Stage1Predictions> PredictStage1(Stage1Net& net, const PoseSamples& samples,
                                                int batch = 256);

// A mirror image shows azimuth a as −a (for a left-right symmetric object, as
// furniture mostly is): azimuth bin k (long, any shape) of a crop is bin
// (N − k) mod N of its mirror, and the other way round (the spec's bin k is
// centred at k·360/N, N = `azimuth_bins`). Elevation is unchanged.
torch::Tensor MirroredAzimuthBins(const torch::Tensor& bins, int64_t azimuth_bins);

// Test-time mirroring: the mean of stage 1's probabilities for the samples
// and for their mirrored crops, the mirror's azimuth bins read through
// MirroredAzimuthBins.
Stage1Predictions AverageMirrored(const Stage1Predictions& plain,
                                  const Stage1Predictions& mirrored);

}  // namespace dmask
