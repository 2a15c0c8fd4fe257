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

// Every view of `model` scored against the query, best first (ties: the
// lower view).
absl::StatusOr<std::vector<std::pair<float, int>>> ScoreViews(
    const CacheReader& cache, int64_t model, const uint8_t* query,
    const TemplateMatchOptions& matching) {
  const TemplateMatcher matcher(matching);
  const int mask_size = cache.options().mask_size;
  const TemplateMatcher::Query prepared = matcher.Prepare(query, mask_size);
  std::vector<uint64_t> rows(static_cast<size_t>(matching.match_size));
  std::vector<std::pair<float, int>> scored;
  for (int view = 0; view < cache.options().grid.views(); ++view) {
    DMASK_ASSIGN_OR_RETURN(const uint8_t* packed, cache.Mask(model, view));
    ReduceMaskRows(packed, mask_size, matching.match_size, rows.data());
    scored.emplace_back(matcher.Score(prepared, rows.data()), view);
  }
  std::stable_sort(scored.begin(), scored.end(),
                   [](const auto& a, const auto& b) { return a.first > b.first; });
  return scored;
}

// `first`, then the best views each at least 80° in azimuth from those
// chosen, up to `count`.
std::vector<int> ChooseStarts(const std::vector<std::pair<float, int>>& scored,
                              const GridSpec& grid, int first, int count) {
  std::vector<int> starts = {first};
  for (const auto& [score, view] : scored) {
    if (static_cast<int>(starts.size()) >= count) break;
    const double azimuth = grid.AzimuthCenter(view / grid.elevation_bins);
    bool apart = true;
    for (const int start : starts) {
      apart =
          apart && AzimuthDistance(azimuth, grid.AzimuthCenter(start / grid.elevation_bins)) >= 80;
    }
    if (apart) starts.push_back(view);
  }
  return starts;
}

}  // namespace

absl::Status MaskPoseOptions::Check() const {
  DMASK_RETURN_IF_ERROR(refine.Check());
  DMASK_RETURN_IF_ERROR(matching.Check());
  if (threads < 1) return absl::InvalidArgumentError(absl::StrCat("threads: ", threads, " < 1"));
  if (starts < 1) return absl::InvalidArgumentError(absl::StrCat("starts: ", starts, " < 1"));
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
    // The given model's best view; the retrieved model's other views when
    // refinement starts from several.
    const int starts = query.refine ? options_.starts : 1;
    if (!answer.cad_retrieved || starts > 1) {
      DMASK_ASSIGN_OR_RETURN(const auto scored, ScoreViews(cache, *cache.Find(answer.cad_id),
                                                           packed->data(), options_.matching));
      if (!answer.cad_retrieved) {
        answer.score = scored.front().first;
        answer.azimuth_bin = scored.front().second / grid.elevation_bins;
        answer.elevation_bin = scored.front().second % grid.elevation_bins;
      }
      answer.starts = ChooseStarts(
          scored, grid, grid.ViewIndex(answer.azimuth_bin, answer.elevation_bin), starts);
    } else {
      answer.starts = {grid.ViewIndex(answer.azimuth_bin, answer.elevation_bin)};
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
        for (const int start : answer.starts) {
          const RefinedPose refined = refiner->Refine(
              **mesh, packed->data(), grid.AzimuthCenter(start / grid.elevation_bins),
              grid.ElevationCenter(start % grid.elevation_bins));
          const double margin = answer.refined ? options_.start_margin : 0;
          if (!answer.refined || refined.iou > answer.refined_pose.iou + margin) {
            answer.refined_pose = refined;
          }
          answer.refined = true;
        }
      });
  for (const absl::Status& error : errors) DMASK_RETURN_IF_ERROR(error);
  return answers;
}

}  // namespace dmask
