#pragma once

// Retrieval's second stage on finer views. The index (index/mask_index.h)
// ranks models by their best D-mask on the cache's grid; a look-alike model
// whose grid view happens to lie nearer the photograph's wins against the
// right one. The fine reranker orders the index's best few models again by
// their best view among a denser set of D-masks of the same models (a second
// cache, e.g. `dmask precompute --azimuth-bins 72 --elevation-bins 20 --size 64`:
// views 5° apart at 64 × 64), compared with the query by plain IoU as D-masks
// (normalized the same way), in two steps:
//  1. every view of the model against the query;
//  2. its best `refit_views` again: when the image border cuts the query's
//     box, each view cut the same way (the refinement's rule, pose/refine.h),
//     otherwise also the query turned in the image plane (±4° and ±8°);
//     with several fine caches (the same grid rendered from other camera
//     distances), each view at every distance.
// A model's fit is its best view's IoU plus prior_weight × the view prior's
// log ratio there (dataset/view_prior.h; 0 without one).
//
// Thread safe: Rerank() keeps no state. The reranker owns its caches.

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "cache/cache.h"
#include "index/exact_retrieval.h"
#include "index/gallery.h"
#include "index/query_mask.h"

namespace dmask {

struct FineRerankOptions {
  int candidates = 8;    // the index's best models reranked
  int refit_views = 24;  // views per model scored again (step 2)
  // In-plane turns of an uncut query: ±turn_step, ±2·turn_step, ... up to
  // turn_steps of them each way (degrees; 0 steps: no turn).
  double turn_step = 4;
  int turn_steps = 2;
  // The view prior's weight against the IoU (with a request's view_prior).
  double prior_weight = 0.02;

  absl::Status Check() const;
};

// A reranked model's best fine view.
struct FineView {
  double azimuth_deg = 0, elevation_deg = 0;  // the fine grid's bin centres
  double distance = 0;  // the camera distance of the cache it came from (radii)
  double iou = 0;       // of that view (cut, or with the query turned) with the query
  double fit = 0;       // iou + prior_weight × the prior's log ratio
};

struct FineRerankResult {
  // The index's answer, at most the request's top_k hits and models.
  RetrievalResult indexed;
  // The index's per-model hits, the first `candidates` of them in fit order,
  // then the rest in the index's order; at most the request's top_k.
  std::vector<RetrievalHit> models;
  std::vector<FineView> views;  // the best view of each reranked model returned, in that order
};

class FineReranker {
 public:
  // Opens `paths`: at least one cache, all of the same grid and mask size,
  // each holding every model of `gallery` (checked: the error names the
  // first missing model and the cache).
  static absl::StatusOr<std::unique_ptr<FineReranker>> Create(const Gallery& gallery,
                                                              const std::vector<std::string>& paths,
                                                              const FineRerankOptions& options);

  // The query retrieved and reranked, as `dmask retrieve --fine-cache` and
  // the server answer it. `request`: the query (packed_query normalized at
  // request.mask_size, its category, top_k, and optionally its view_prior;
  // its prior_weight is the index's, not used here). `cut`: the query's cut
  // by the image border (index/query_mask.h CutByBorder; none: uncut).
  // `retrieve` (the index, or exact retrieval) is asked for
  // IndexTopK(request.top_k) models, so that `candidates` of them are
  // reranked even when fewer are returned.
  absl::StatusOr<FineRerankResult> Retrieve(const RetrievalRequest& request, const MaskCut& cut,
                                            const RetrieveFunction& retrieve) const;

  // The models to ask the index for: max(top_k, candidates).
  int IndexTopK(int top_k) const;

  // Retrieve's second step: `indexed` is the index's answer to `request`
  // asked for IndexTopK(request.top_k) models.
  absl::StatusOr<FineRerankResult> Rerank(const RetrievalRequest& request, const MaskCut& cut,
                                          const RetrievalResult& indexed) const;

  const FineRerankOptions& options() const { return options_; }

 private:
  FineReranker(std::vector<std::unique_ptr<CacheReader>> fine, const FineRerankOptions& options);

  std::vector<std::unique_ptr<CacheReader>> fine_;
  FineRerankOptions options_;
};

}  // namespace dmask
