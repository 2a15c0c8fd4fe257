#pragma once

// Multi-scale template matching of masks, the paper's retrieval score. The
// score of a query against a gallery mask is the best normalized
// cross-correlation (OpenCV's TM_CCORR_NORMED) over the scales and over every
// shift each scale allows: for binary masks that is |A ∩ B| / sqrt(|A|·|B|)
// at the best alignment (B restricted to the window under A), in [0, 1], 1
// for identical masks, 0 when nothing overlaps. Scores compare across queries
// and galleries.
//
// Masks are matched at R×R (R = match_size ≤ 64), reduced from the cache's
// S×S by area (a pixel is set when at least half of it is covered), one
// 64-bit word per row, column x in bit x. At scale s the query is resampled
// to n = round(s·R) from its S×S mask; when n ≤ R it slides over the gallery
// mask, when n > R the gallery mask slides over it. The counts are popcounts
// of ANDed rows, so a score equals cv::matchTemplate's on the same binary
// images (tests/index/template_matcher_test.cc checks that) at a small
// fraction of its cost; every shift the query needs is prepared once, so
// Score() touches only the gallery rows. Thread safe: Score() keeps no state.

#include <cstdint>
#include <vector>

#include "absl/status/status.h"

namespace dmask {

struct TemplateMatchOptions {
  // R: masks are compared at R×R.
  int match_size = 64;
  // Relative scales of the query to the gallery mask; the default covers
  // 0.8–1.25 in steps of about 12 %.
  std::vector<double> scales = {0.8, 0.89, 1.0, 1.12, 1.25};

  absl::Status Check() const;
};

// Reduces a packed S×S mask (renderer/mask.h layout) to `size` rows of
// `size` bits by area; `rows` holds `size` words.
void ReduceMaskRows(const uint8_t* packed, int mask_size, int size, uint64_t* rows);

class TemplateMatcher {
 public:
  // `options` must pass Check().
  explicit TemplateMatcher(const TemplateMatchOptions& options);

  struct Query;
  // Prepares a packed S×S query for many scores.
  Query Prepare(const uint8_t* packed_query, int mask_size) const;
  // Best score of the query against gallery rows (match_size words).
  float Score(const Query& query, const uint64_t* gallery_rows) const;

  int match_size() const { return options_.match_size; }

 private:
  TemplateMatchOptions options_;
};

struct TemplateMatcher::Query {
  struct Scale {
    int side = 0;    // n
    int shifts = 0;  // |R − n| + 1 positions along each axis
    // n ≤ R: the query's rows moved right by dx, shifts × n words.
    // n > R: the query's rows moved left by dx, cut to R bits, shifts × n words.
    std::vector<uint64_t> rows;
    int64_t query_count = 0;  // n ≤ R: set pixels of the query
    // n > R: set pixels of the query under the gallery at (dx, dy), shifts² values.
    std::vector<int32_t> window_counts;
  };
  std::vector<Scale> scales;
  std::vector<uint64_t> rows;  // the query at R×R, as gallery rows
};

}  // namespace dmask
