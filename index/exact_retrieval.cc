#include "index/exact_retrieval.h"

#include <algorithm>
#include <set>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "renderer/library.h"
#include "renderer/mask.h"
#include "util/parallel.h"
#include "util/status.h"

namespace dmask {

absl::Status CheckRetrievalRequest(const Gallery& gallery, const RetrievalRequest& request) {
  if (request.packed_query == nullptr) return absl::InvalidArgumentError("no query mask");
  DMASK_RETURN_IF_ERROR(CheckMaskSize(request.mask_size, "query mask size"));
  if (request.top_k < 1) {
    return absl::InvalidArgumentError(absl::StrCat("top must be positive, got ", request.top_k));
  }
  if (request.category.empty()) return absl::OkStatus();
  // Every query comes here: a scan that stops at the first match, and the
  // sorted list only for the error.
  for (const GalleryModel& model : gallery.models) {
    if (model.category == request.category) return absl::OkStatus();
  }
  return absl::InvalidArgumentError(
      absl::StrCat("category: unknown '", request.category,
                   "'; the gallery has: ", absl::StrJoin(gallery.Categories(), ", ")));
}

RetrievalResult RankScoredEntries(const Gallery& gallery, const std::vector<ScoredEntry>& scored,
                                  int top_k, const ViewPrior* prior, double prior_weight) {
  // The order's key per entry (its score, with the prior's term) and its
  // position in `scored`.
  const bool with_prior = prior != nullptr && prior_weight > 0;
  std::vector<std::pair<double, size_t>> order(scored.size());
  for (size_t i = 0; i < scored.size(); ++i) {
    double key = scored[i].score;
    if (with_prior) {
      const GalleryEntry& entry = gallery.entries[static_cast<size_t>(scored[i].entry)];
      key += prior_weight * prior->LogRatio(gallery.Category(scored[i].entry),
                                            gallery.grid.AzimuthCenter(entry.azimuth_bin),
                                            gallery.grid.ElevationCenter(entry.elevation_bin));
    }
    order[i] = {key, i};
  }
  std::sort(order.begin(), order.end(), [&](const auto& a, const auto& b) {
    return a.first != b.first ? a.first > b.first : scored[a.second].entry < scored[b.second].entry;
  });
  auto hit_of = [&](const ScoredEntry& item) {
    const GalleryEntry& entry = gallery.entries[static_cast<size_t>(item.entry)];
    const GalleryModel& model = gallery.models[static_cast<size_t>(entry.model)];
    RetrievalHit hit;
    hit.model = entry.model;
    hit.model_id = model.id;
    hit.instance = Pix3dInstanceOf(model.id);
    hit.category = model.category;
    hit.azimuth_bin = entry.azimuth_bin;
    hit.elevation_bin = entry.elevation_bin;
    hit.score = item.score;
    return hit;
  };
  const size_t top = static_cast<size_t>(top_k);
  RetrievalResult result;
  // A model's later views are passed over by its index; only a model not
  // seen yet needs its instance looked up (its variants share one).
  std::set<int32_t> seen_models;
  std::set<std::string> seen_instances;
  for (const auto& [key, position] : order) {
    const ScoredEntry& item = scored[position];
    if (result.hits.size() >= top && result.per_model.size() >= top) break;
    if (result.hits.size() < top) result.hits.push_back(hit_of(item));
    if (result.per_model.size() >= top ||
        !seen_models.insert(gallery.entries[static_cast<size_t>(item.entry)].model).second) {
      continue;
    }
    RetrievalHit hit = hit_of(item);
    if (seen_instances.insert(hit.instance).second) result.per_model.push_back(std::move(hit));
  }
  return result;
}

absl::StatusOr<RetrievalResult> RetrieveExact(const Gallery& gallery,
                                              const RetrievalRequest& request,
                                              const TemplateMatchOptions& options, int threads) {
  DMASK_RETURN_IF_ERROR(CheckRetrievalRequest(gallery, request));
  TemplateMatchOptions matching = options;
  matching.match_size = gallery.match_size;
  DMASK_RETURN_IF_ERROR(matching.Check());
  std::vector<int64_t> entries;
  for (int64_t entry = 0; entry < gallery.size(); ++entry) {
    if (request.category.empty() || gallery.Category(entry) == request.category) {
      entries.push_back(entry);
    }
  }
  const TemplateMatcher matcher(matching);
  const TemplateMatcher::Query query = matcher.Prepare(request.packed_query, request.mask_size);
  std::vector<ScoredEntry> scored(entries.size());
  constexpr int64_t kBlock = 256;
  const int64_t blocks = (static_cast<int64_t>(entries.size()) + kBlock - 1) / kBlock;
  ParallelFor(blocks, threads, [&](int64_t block, int) {
    const size_t end = std::min(entries.size(), static_cast<size_t>((block + 1) * kBlock));
    for (size_t i = static_cast<size_t>(block * kBlock); i < end; ++i) {
      scored[i] = {entries[i], matcher.Score(query, gallery.Rows(entries[i]))};
    }
  });
  return RankScoredEntries(gallery, scored, request.top_k, request.view_prior,
                           request.prior_weight);
}

}  // namespace dmask
