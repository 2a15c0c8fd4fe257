#include "index/exact_retrieval.h"

#include <algorithm>
#include <mutex>
#include <set>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "util/parallel.h"
#include "util/status.h"

namespace dmask {

absl::Status CheckRetrievalRequest(const CacheReader& cache, const RetrievalRequest& request) {
  if (request.packed_query == nullptr) return absl::InvalidArgumentError("no query mask");
  if (request.top_k < 1) {
    return absl::InvalidArgumentError(absl::StrCat("top must be positive, got ", request.top_k));
  }
  if (request.category.empty()) return absl::OkStatus();
  std::set<std::string> categories;
  for (int64_t i = 0; i < cache.model_count(); ++i) categories.insert(cache.model(i).category);
  if (categories.count(request.category) == 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("unknown category '", request.category,
                     "'; the cache has: ", absl::StrJoin(categories, ", ")));
  }
  return absl::OkStatus();
}

RetrievalResult RankScoredEntries(const CacheReader& cache, std::vector<ScoredEntry> scored,
                                  int top_k) {
  std::sort(scored.begin(), scored.end(), [](const ScoredEntry& a, const ScoredEntry& b) {
    return a.score != b.score ? a.score > b.score : a.entry < b.entry;
  });
  const GridSpec& grid = cache.options().grid;
  auto hit_of = [&](const ScoredEntry& item) {
    RetrievalHit hit;
    hit.model = item.entry / grid.views();
    const int view = static_cast<int>(item.entry % grid.views());
    hit.model_id = cache.model(hit.model).id;
    hit.category = cache.model(hit.model).category;
    hit.azimuth_bin = view / grid.elevation_bins;
    hit.elevation_bin = view % grid.elevation_bins;
    hit.score = item.score;
    return hit;
  };
  const size_t top = static_cast<size_t>(top_k);
  RetrievalResult result;
  std::set<int64_t> seen_models;
  for (const ScoredEntry& item : scored) {
    if (result.hits.size() >= top && result.per_model.size() >= top) break;
    if (result.hits.size() < top) result.hits.push_back(hit_of(item));
    if (result.per_model.size() < top && seen_models.insert(item.entry / grid.views()).second) {
      result.per_model.push_back(hit_of(item));
    }
  }
  return result;
}

absl::StatusOr<RetrievalResult> RetrieveExact(const CacheReader& cache,
                                              const RetrievalRequest& request,
                                              const TemplateMatchOptions& options, int threads) {
  DMASK_RETURN_IF_ERROR(CheckRetrievalRequest(cache, request));
  TemplateMatchOptions matching = options;
  matching.mask_size = cache.options().mask_size;
  DMASK_RETURN_IF_ERROR(matching.Check());
  std::vector<int64_t> models;
  for (int64_t i = 0; i < cache.model_count(); ++i) {
    if (request.category.empty() || cache.model(i).category == request.category) {
      models.push_back(i);
    }
  }
  const TemplateMatcher matcher(matching);
  const TemplateMatcher::Query query = matcher.Prepare(request.packed_query);
  const int views = cache.options().grid.views();
  std::vector<ScoredEntry> scored(models.size() * static_cast<size_t>(views));
  absl::Status failure;
  std::mutex failure_mutex;
  ParallelFor(static_cast<int64_t>(models.size()), threads, [&](int64_t m, int) {
    const int64_t model = models[static_cast<size_t>(m)];
    auto masks = cache.Grid(model);
    if (!masks.ok()) {
      std::lock_guard<std::mutex> lock(failure_mutex);
      failure = masks.status();
      return;
    }
    for (int view = 0; view < views; ++view) {
      scored[static_cast<size_t>(m) * views + view] = {
          model * views + view, matcher.Score(query, *masks + cache.options().mask_bytes() * view)};
    }
  });
  DMASK_RETURN_IF_ERROR(failure);
  return RankScoredEntries(cache, std::move(scored), request.top_k);
}

}  // namespace dmask
