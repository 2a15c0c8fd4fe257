#include "index/exact_retrieval.h"

#include <algorithm>
#include <mutex>
#include <set>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "util/parallel.h"
#include "util/status.h"

namespace dmask {

absl::StatusOr<RetrievalResult> RetrieveExact(const CacheReader& cache,
                                              const RetrievalRequest& request,
                                              const TemplateMatchOptions& options, int threads) {
  if (request.packed_query == nullptr) return absl::InvalidArgumentError("no query mask");
  if (request.top_k < 1) {
    return absl::InvalidArgumentError(absl::StrCat("top must be positive, got ", request.top_k));
  }
  TemplateMatchOptions matching = options;
  matching.mask_size = cache.options().mask_size;
  DMASK_RETURN_IF_ERROR(matching.Check());
  std::vector<int64_t> models;
  std::set<std::string> categories;
  for (int64_t i = 0; i < cache.model_count(); ++i) {
    categories.insert(cache.model(i).category);
    if (request.category.empty() || cache.model(i).category == request.category) {
      models.push_back(i);
    }
  }
  if (!request.category.empty() && categories.count(request.category) == 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("unknown category '", request.category,
                     "'; the cache has: ", absl::StrJoin(categories, ", ")));
  }
  const TemplateMatcher matcher(matching);
  const TemplateMatcher::Query query = matcher.Prepare(request.packed_query);
  const GridSpec& grid = cache.options().grid;
  std::vector<float> scores(models.size() * static_cast<size_t>(grid.views()), 0.0f);
  absl::Status failure;
  std::mutex failure_mutex;
  ParallelFor(static_cast<int64_t>(models.size()), threads, [&](int64_t m, int) {
    auto masks = cache.Grid(models[static_cast<size_t>(m)]);
    if (!masks.ok()) {
      std::lock_guard<std::mutex> lock(failure_mutex);
      failure = masks.status();
      return;
    }
    for (int view = 0; view < grid.views(); ++view) {
      scores[static_cast<size_t>(m) * grid.views() + view] =
          matcher.Score(query, *masks + cache.options().mask_bytes() * view);
    }
  });
  DMASK_RETURN_IF_ERROR(failure);

  auto hit_of = [&](size_t slot) {
    RetrievalHit hit;
    hit.model = models[slot / static_cast<size_t>(grid.views())];
    const int view = static_cast<int>(slot % static_cast<size_t>(grid.views()));
    hit.model_id = cache.model(hit.model).id;
    hit.category = cache.model(hit.model).category;
    hit.azimuth_bin = view / grid.elevation_bins;
    hit.elevation_bin = view % grid.elevation_bins;
    hit.score = scores[slot];
    return hit;
  };
  // Ties break by slot, so results are deterministic.
  auto better = [&scores](size_t a, size_t b) {
    return scores[a] != scores[b] ? scores[a] > scores[b] : a < b;
  };
  std::vector<size_t> order(scores.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  const size_t top = std::min(order.size(), static_cast<size_t>(request.top_k));
  std::partial_sort(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(top), order.end(),
                    better);
  RetrievalResult result;
  for (size_t i = 0; i < top; ++i) result.hits.push_back(hit_of(order[i]));

  std::vector<size_t> best_per_model;
  for (size_t m = 0; m < models.size(); ++m) {
    size_t best = m * static_cast<size_t>(grid.views());
    for (int view = 1; view < grid.views(); ++view) {
      const size_t slot = m * static_cast<size_t>(grid.views()) + static_cast<size_t>(view);
      if (better(slot, best)) best = slot;
    }
    best_per_model.push_back(best);
  }
  const size_t top_models = std::min(best_per_model.size(), static_cast<size_t>(request.top_k));
  std::partial_sort(best_per_model.begin(),
                    best_per_model.begin() + static_cast<std::ptrdiff_t>(top_models),
                    best_per_model.end(), better);
  for (size_t i = 0; i < top_models; ++i) result.per_model.push_back(hit_of(best_per_model[i]));
  return result;
}

}  // namespace dmask
