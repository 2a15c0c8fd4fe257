#include "pose/mask_pose.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "index/query_mask.h"
#include "renderer/library.h"
#include "util/parallel.h"
#include "util/status.h"

namespace dmask {
namespace {

absl::Status QueryError(size_t query, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat("query ", query, ": ", what));
}

// The view of `model` whose D-mask best matches the query (ties: the lower view).
absl::Status ChooseBestView(const CacheReader& cache, int64_t model, const uint8_t* query,
                            const TemplateMatchOptions& matching, MaskPoseAnswer* answer) {
  const TemplateMatcher matcher(matching);
  const int mask_size = cache.options().mask_size;
  const TemplateMatcher::Query prepared = matcher.Prepare(query, mask_size);
  const GridSpec& grid = cache.options().grid;
  std::vector<uint64_t> rows(static_cast<size_t>(matching.match_size));
  float best = -1;
  for (int a = 0; a < grid.azimuth_bins; ++a) {
    for (int e = 0; e < grid.elevation_bins; ++e) {
      DMASK_ASSIGN_OR_RETURN(const uint8_t* packed, cache.Mask(model, grid.ViewIndex(a, e)));
      ReduceMaskRows(packed, mask_size, matching.match_size, rows.data());
      const float score = matcher.Score(prepared, rows.data());
      if (score > best) {
        best = score;
        answer->azimuth_bin = a;
        answer->elevation_bin = e;
      }
    }
  }
  answer->score = best;
  return absl::OkStatus();
}

}  // namespace

absl::Status MaskPoseOptions::Check() const {
  DMASK_RETURN_IF_ERROR(refine.Check());
  DMASK_RETURN_IF_ERROR(matching.Check());
  if (threads < 1) return absl::InvalidArgumentError(absl::StrCat("threads: ", threads, " < 1"));
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<MaskPoseEstimator>> MaskPoseEstimator::Create(
    const MaskPoseOptions& options) {
  DMASK_RETURN_IF_ERROR(options.Check());
  return std::unique_ptr<MaskPoseEstimator>(new MaskPoseEstimator(options));
}

absl::StatusOr<std::vector<MaskPoseAnswer>> MaskPoseEstimator::Estimate(
    const std::vector<MaskPoseQuery>& queries, const CacheReader& cache,
    const RetrieveFunction& retrieve) const {
  const GridSpec& grid = cache.options().grid;
  QueryMaskOptions mask_options;
  mask_options.mask_size = cache.options().mask_size;
  std::vector<MaskPoseAnswer> answers(queries.size());
  for (size_t i = 0; i < queries.size(); ++i) {
    const MaskPoseQuery& query = queries[i];
    MaskPoseAnswer& answer = answers[i];
    absl::StatusOr<std::vector<uint8_t>> packed = NormalizeMask(query.mask, mask_options);
    if (!packed.ok()) return QueryError(i, packed.status().message());
    if (!query.cad_id.empty()) {
      const std::optional<int64_t> model = cache.Find(query.cad_id);
      if (!model) {
        return QueryError(i, absl::StrCat("CAD model '", query.cad_id, "' is not in the cache"));
      }
      answer.cad_id = query.cad_id;
      answer.category = cache.model(*model).category;
      DMASK_RETURN_IF_ERROR(
          ChooseBestView(cache, *model, packed->data(), options_.matching, &answer));
    } else {
      RetrievalRequest request;
      request.packed_query = packed->data();
      request.mask_size = mask_options.mask_size;
      request.category = query.category;
      request.top_k = 1;
      absl::StatusOr<RetrievalResult> found = retrieve(request);
      if (!found.ok()) {
        return absl::Status(found.status().code(),
                            absl::StrCat("query ", i, ": retrieval: ", found.status().message()));
      }
      if (found->hits.empty()) return QueryError(i, "retrieval found no CAD model");
      const RetrievalHit& hit = found->hits.front();
      answer.cad_id = hit.model_id;
      answer.category = hit.category;
      answer.cad_retrieved = true;
      answer.score = hit.score;
      answer.azimuth_bin = hit.azimuth_bin;
      answer.elevation_bin = hit.elevation_bin;
    }
    answer.instance = Pix3dInstanceOf(answer.cad_id);
    answer.azimuth_deg = grid.AzimuthCenter(answer.azimuth_bin);
    answer.elevation_deg = grid.ElevationCenter(answer.elevation_bin);
    answer.dmask_view = grid.ViewIndex(answer.azimuth_bin, answer.elevation_bin);
  }

  QueryMaskOptions refine_mask;
  refine_mask.mask_size = options_.refine.mask_size;
  std::vector<absl::Status> errors(queries.size());
  std::vector<std::unique_ptr<PoseRefiner>> refiners(static_cast<size_t>(options_.threads));
  ParallelFor(
      static_cast<int64_t>(queries.size()), options_.threads, [&](int64_t index, int worker) {
        const size_t i = static_cast<size_t>(index);
        if (!queries[i].refine) return;
        std::unique_ptr<PoseRefiner>& refiner = refiners[static_cast<size_t>(worker)];
        if (!refiner) refiner = std::make_unique<PoseRefiner>(options_.refine);
        MaskPoseAnswer& answer = answers[i];
        absl::StatusOr<std::shared_ptr<const ModelMesh>> mesh =
            meshes_.Get(cache.model(*cache.Find(answer.cad_id)));
        if (!mesh.ok()) {
          errors[i] =
              absl::Status(mesh.status().code(),
                           absl::StrCat("query ", i, ": refinement: ", mesh.status().message()));
          return;
        }
        absl::StatusOr<std::vector<uint8_t>> packed = NormalizeMask(queries[i].mask, refine_mask);
        if (!packed.ok()) {
          errors[i] = QueryError(i, packed.status().message());
          return;
        }
        answer.refined_pose =
            refiner->Refine(**mesh, packed->data(), answer.azimuth_deg, answer.elevation_deg);
        answer.refined = true;
      });
  for (const absl::Status& error : errors) DMASK_RETURN_IF_ERROR(error);
  return answers;
}

}  // namespace dmask
