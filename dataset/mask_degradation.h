#pragma once

// Object masks made worse the way real ones are: a detector's ragged
// boundary, a mask a pixel or two too fat or thin, holes, thin parts (chair
// legs) lost, a straight occluder edge or the image border cutting part away.
// Used for the retrieval benchmark's queries and the synthetic datasets'
// predicted masks. Deterministic for the state of `random`.

#include <opencv2/core.hpp>
#include <random>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace dmask {

struct MaskDegradation {
  std::string name;
  int noise_px = 0;  // amplitude of the boundary noise (blur radius of the field)
  int morph_px = 0;  // erosion or dilation by 1..morph_px pixels, one or the other at random
  // Fraction of the object cut away beyond a straight occluder edge, uniform
  // in [low, high]; 0, 0: none.
  double occlusion_low = 0;
  double occlusion_high = 0;
  double truncation_prob = 0;  // chance that an image border cuts 10–20 % away
  int max_holes = 0;           // 0..max_holes holes inside the mask
  double hole_radius = 0.06;   // hole radius, as a fraction of the box's larger side
  // Parts thinner than about 2·thin_part_px + 1 pixels are lost (a morphological
  // opening, with the mask's bulk kept), as detectors miss chair legs.
  int thin_part_px = 0;
  // Pixel amounts above are for an object 128 pixels across; scale them with
  // the mask's box (clamped to [0.25, 4]) so small objects keep their shape.
  bool relative_to_box = false;
};

// The retrieval benchmark's query levels: clean, light, medium, heavy.
const std::vector<MaskDegradation>& RetrievalQueryLevels();
// A detector's predicted masks: light, medium, heavy (docs/datasets.md).
const std::vector<MaskDegradation>& PredictedMaskLevels();
absl::StatusOr<MaskDegradation> PredictedMaskLevel(const std::string& name);

// `mask` is 0 / 255; so is the result, of the same size.
cv::Mat1b DegradeMask(const cv::Mat1b& mask, const MaskDegradation& level, std::mt19937* random);

}  // namespace dmask
