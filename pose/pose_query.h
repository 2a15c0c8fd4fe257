#pragma once

// What the two pose estimators (posenet/pose_estimator.h with a photograph,
// pose/mask_pose.h from the mask alone) share for each query: the errors that
// name it, and the CAD model it is answered with.

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "cache/cache.h"
#include "index/exact_retrieval.h"

namespace dmask {

// INVALID_ARGUMENT "query N: what".
absl::Status QueryError(size_t query, absl::string_view what);

struct CadChoice {
  bool retrieved = false;
  // At least one. When retrieved: the best D-mask of each of the best models
  // (distinct instances), best first. When given: that model alone (its id
  // and category; no score or bins).
  std::vector<RetrievalHit> models;
};

// The CAD model the query names (it must be in `cache`), or else the best
// retrieval hit for `packed` (the query's mask normalized at the cache's mask
// size; read only when `cad_id` is empty) among `category`'s models, with
// the best `models` models in CadChoice::models. Errors name the query.
absl::StatusOr<CadChoice> ChooseCadModel(size_t query, const std::string& cad_id,
                                         const std::string& category, const uint8_t* packed,
                                         const CacheReader& cache, const RetrieveFunction& retrieve,
                                         int models = 1);

}  // namespace dmask
