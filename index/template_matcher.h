#pragma once

// Multi-scale template matching of normalized masks, the paper's retrieval
// (OpenCV matchTemplate at several scales). The score of a query against a
// gallery mask is the best normalized cross-correlation (TM_CCORR_NORMED)
// over the scales and the shifts the scale allows: for binary masks that is
// |A ∩ B| / sqrt(|A|·|B|) at the best alignment, in [0, 1], 1 for identical
// masks, so scores compare across queries and galleries.
//
// At scale s < 1 the query shrinks to s·S and slides over the gallery mask;
// at s > 1 the gallery mask shrinks to S/s and slides over the query; s = 1
// overlays them. Thread safe: Score() keeps no state.

#include <cstdint>
#include <opencv2/core.hpp>
#include <vector>

#include "absl/status/status.h"

namespace dmask {

struct TemplateMatchOptions {
  int mask_size = 128;
  // Relative scales of query to gallery; the default covers 0.8–1.25.
  std::vector<double> scales = {0.8, 0.89, 1.0, 1.12, 1.25};

  absl::Status Check() const;
};

class TemplateMatcher {
 public:
  explicit TemplateMatcher(const TemplateMatchOptions& options);

  // Prepares a packed query (renderer/mask.h layout) once for many scores.
  struct Query {
    cv::Mat1f full;                 // S×S, 0/1
    std::vector<cv::Mat1f> shrunk;  // one per scale < 1
  };
  Query Prepare(const uint8_t* packed_query) const;

  // Best score of the query against one packed gallery mask.
  float Score(const Query& query, const uint8_t* packed_gallery) const;

 private:
  TemplateMatchOptions options_;
};

}  // namespace dmask
