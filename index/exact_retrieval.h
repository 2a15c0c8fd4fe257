#pragma once

// Retrieval requests and results, and the paper's retrieval as a reference
// ("--exact"): a query mask against every gallery mask of its category by
// multi-scale template matching, no index. The FLANN index is measured
// against it.

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "dataset/view_prior.h"
#include "index/gallery.h"
#include "index/template_matcher.h"

namespace dmask {

struct RetrievalHit {
  int64_t model = 0;  // into Gallery::models
  std::string model_id;
  std::string instance;  // Pix3dInstanceOf(model_id) (renderer/library.h)
  std::string category;
  int azimuth_bin = 0;
  int elevation_bin = 0;
  float score = 0;  // TemplateMatcher score, in [0, 1]
};

struct RetrievalResult {
  std::vector<RetrievalHit> hits;  // best first, at most top_k
  // Each model's best view, best first, at most top_k; the per-image variants
  // of one Pix3D instance count as one model (the best of them stands for it).
  std::vector<RetrievalHit> per_model;
};

struct RetrievalRequest {
  const uint8_t* packed_query = nullptr;  // S×S, normalized (index/query_mask.h)
  int mask_size = 128;                    // S
  std::string category;                   // empty: every category
  int top_k = 5;
  // Optional, not owned: how often each view of a category is photographed
  // (dataset/view_prior.h). Entries are then ordered by their score plus
  // prior_weight × the prior's log ratio at their bins' centres, so that of
  // views that match alike (a symmetric model's two ends) the one photographs
  // show comes first. Hits keep their template-matching score.
  const ViewPrior* view_prior = nullptr;
  double prior_weight = 0.01;
};

struct ScoredEntry {
  int64_t entry = 0;  // into Gallery::entries
  float score = 0;
};

// Retrieval as a caller has it (an index, or exact matching), for the
// modules that take either.
using RetrieveFunction = std::function<absl::StatusOr<RetrievalResult>(const RetrievalRequest&)>;

// Rejects a request without a query or top_k, or with a category the
// gallery does not have (the error lists those it has).
absl::Status CheckRetrievalRequest(const Gallery& gallery, const RetrievalRequest& request);

// Orders scored entries best first (ties: lower entry first) into the top_k
// hits and each model's best view (the first of its instance's entries in
// that order). With a prior, by score + prior_weight × its log ratio.
RetrievalResult RankScoredEntries(const Gallery& gallery, const std::vector<ScoredEntry>& scored,
                                  int top_k, const ViewPrior* prior = nullptr,
                                  double prior_weight = 0);

// Scores every entry of the category on `threads` threads.
absl::StatusOr<RetrievalResult> RetrieveExact(const Gallery& gallery,
                                              const RetrievalRequest& request,
                                              const TemplateMatchOptions& options, int threads);

}  // namespace dmask
