#pragma once

// `dmask features`: every image of a dataset through the frozen encoders,
// once, into a feature file (midlevel/feature_file.h). Each image is cropped
// around its object's box (CropObject; the annotation's bbox, else the box
// of its mask), run through every encoder in batches, and the encoders'
// 8 channels are concatenated in the order given (normal then reshading is
// the paper's 16×16×16).

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "midlevel/feature_extractor.h"
#include "midlevel/options.h"

namespace dmask {

struct FeatureComputeSummary {
  int64_t images = 0;
  int64_t skipped_missing = 0;  // with FeatureComputeOptions::skip_missing
  int channels = 0;
  double seconds = 0;
};

absl::StatusOr<FeatureComputeSummary> ComputeFeatures(const std::string& dataset_root,
                                                      const FeatureComputeOptions& options,
                                                      const std::string& out);

}  // namespace dmask
