#include "pose/pose_query.h"

#include "absl/strings/str_cat.h"

namespace dmask {

absl::Status QueryError(size_t query, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat("query ", query, ": ", what));
}

absl::StatusOr<CadChoice> ChooseCadModel(size_t query, const std::string& cad_id,
                                         const std::string& category, const uint8_t* packed,
                                         const CacheReader& cache, const RetrieveFunction& retrieve,
                                         int models) {
  CadChoice choice;
  if (!cad_id.empty()) {
    const std::optional<int64_t> model = cache.Find(cad_id);
    if (!model) {
      return QueryError(query, absl::StrCat("CAD model '", cad_id, "' is not in the cache"));
    }
    RetrievalHit given;
    given.model_id = cad_id;
    given.category = cache.model(*model).category;
    choice.models = {given};
    return choice;
  }
  RetrievalRequest request;
  request.packed_query = packed;
  request.mask_size = cache.options().mask_size;
  request.category = category;
  request.top_k = models;
  absl::StatusOr<RetrievalResult> found = retrieve(request);
  if (!found.ok()) {
    return absl::Status(found.status().code(),
                        absl::StrCat("query ", query, ": retrieval: ", found.status().message()));
  }
  if (found->hits.empty()) return QueryError(query, "retrieval found no CAD model");
  choice.retrieved = true;
  choice.models = found->per_model;
  if (choice.models.empty()) choice.models = {found->hits.front()};
  if (choice.models.size() > static_cast<size_t>(models)) choice.models.resize(models);
  return choice;
}

}  // namespace dmask
