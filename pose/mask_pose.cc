#include "pose/mask_pose.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "absl/strings/str_cat.h"
#include "index/query_mask.h"
#include "pose/pose_query.h"
#include "pose/symmetry.h"
#include "renderer/library.h"
#include "util/status.h"

namespace dmask {
namespace {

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

// The angle (degrees) between the directions the camera looks from at two
// views (azimuth, elevation).
double ViewSeparation(double azimuth_a, double elevation_a, double azimuth_b, double elevation_b) {
  constexpr double kRadians = M_PI / 180;
  const double cosine = std::sin(elevation_a * kRadians) * std::sin(elevation_b * kRadians) +
                        std::cos(elevation_a * kRadians) * std::cos(elevation_b * kRadians) *
                            std::cos((azimuth_a - azimuth_b) * kRadians);
  return std::acos(std::clamp(cosine, -1.0, 1.0)) / kRadians;
}

// `first`, then the best views each at least `separation` degrees (between
// viewing directions) from those chosen, up to `count`.
std::vector<int> ChooseStarts(const std::vector<std::pair<float, int>>& scored,
                              const GridSpec& grid, int first, int count, double separation) {
  std::vector<int> starts = {first};
  for (const auto& [score, view] : scored) {
    if (static_cast<int>(starts.size()) >= count) break;
    const double azimuth = grid.AzimuthCenter(view / grid.elevation_bins);
    const double elevation = grid.ElevationCenter(view % grid.elevation_bins);
    bool apart = true;
    for (const int start : starts) {
      apart = apart &&
              ViewSeparation(azimuth, elevation, grid.AzimuthCenter(start / grid.elevation_bins),
                             grid.ElevationCenter(start % grid.elevation_bins)) >= separation;
    }
    if (apart) starts.push_back(view);
  }
  return starts;
}

// The answer with `hit`'s model (retrieved, or given: then its bins are
// its best view's), and the views refinement starts from: the retrieved
// model's other views only when refinement starts from several.
absl::StatusOr<MaskPoseAnswer> AnswerWith(const RetrievalHit& hit, bool retrieved,
                                          const uint8_t* query, int starts,
                                          const CacheReader& cache,
                                          const MaskPoseOptions& options) {
  const GridSpec& grid = cache.options().grid;
  MaskPoseAnswer answer;
  answer.cad_id = hit.model_id;
  answer.instance = Pix3dInstanceOf(hit.model_id);
  answer.category = hit.category;
  answer.cad_retrieved = retrieved;
  answer.score = hit.score;
  answer.azimuth_bin = hit.azimuth_bin;
  answer.elevation_bin = hit.elevation_bin;
  if (!retrieved || starts > 1) {
    DMASK_ASSIGN_OR_RETURN(const auto scored,
                           ScoreViews(cache, *cache.Find(answer.cad_id), query, options.matching));
    if (!retrieved) {
      answer.score = scored.front().first;
      answer.azimuth_bin = scored.front().second / grid.elevation_bins;
      answer.elevation_bin = scored.front().second % grid.elevation_bins;
    }
    answer.starts =
        ChooseStarts(scored, grid, grid.ViewIndex(answer.azimuth_bin, answer.elevation_bin), starts,
                     options.start_separation);
  } else {
    answer.starts = {grid.ViewIndex(answer.azimuth_bin, answer.elevation_bin)};
  }
  answer.azimuth_deg = grid.AzimuthCenter(answer.azimuth_bin);
  answer.elevation_deg = grid.ElevationCenter(answer.elevation_bin);
  answer.dmask_view = grid.ViewIndex(answer.azimuth_bin, answer.elevation_bin);
  return answer;
}

}  // namespace

absl::Status MaskPoseOptions::Check() const {
  DMASK_RETURN_IF_ERROR(refine.Check());
  DMASK_RETURN_IF_ERROR(matching.Check());
  if (threads < 1) return absl::InvalidArgumentError(absl::StrCat("threads: ", threads, " < 1"));
  if (starts < 1) return absl::InvalidArgumentError(absl::StrCat("starts: ", starts, " < 1"));
  if (!(start_separation >= 0 && start_separation <= 180)) {
    return absl::InvalidArgumentError(
        absl::StrCat("start_separation must be in [0, 180] degrees, got ", start_separation));
  }
  if (!(prior_weight >= 0) || !std::isfinite(prior_weight)) {
    return absl::InvalidArgumentError(
        absl::StrCat("prior_weight must be a number >= 0, got ", prior_weight));
  }
  if (candidates < 1 || candidates > kMaxCandidates) {
    return absl::InvalidArgumentError(
        absl::StrCat("candidates must be in 1..", kMaxCandidates, ", got ", candidates));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<MaskPoseEstimator>> MaskPoseEstimator::Create(
    const MaskPoseOptions& options, ViewPrior prior) {
  DMASK_RETURN_IF_ERROR(options.Check());
  return std::unique_ptr<MaskPoseEstimator>(new MaskPoseEstimator(options, std::move(prior)));
}

absl::StatusOr<std::vector<MaskPoseAnswer>> MaskPoseEstimator::Estimate(
    const std::vector<MaskPoseQuery>& queries, const CacheReader& cache,
    const RetrieveFunction& retrieve) const {
  const GridSpec& grid = cache.options().grid;
  QueryMaskOptions mask_options;
  mask_options.mask_size = cache.options().mask_size;
  // Each query's candidate answers (one unless the model is retrieved and
  // refined with several candidates), and the refinement tasks, in order.
  std::vector<std::vector<MaskPoseAnswer>> candidates(queries.size());
  std::vector<RefineTask> tasks;
  const bool use_prior = !prior_.empty() && options_.prior_weight > 0;
  std::map<int64_t, std::vector<double>> symmetries;  // by model, with a prior
  for (size_t i = 0; i < queries.size(); ++i) {
    const MaskPoseQuery& query = queries[i];
    absl::StatusOr<std::vector<uint8_t>> packed = NormalizeMask(query.mask, mask_options);
    if (!packed.ok()) return QueryError(i, packed.status().message());
    const int models = query.refine ? options_.candidates : 1;
    DMASK_ASSIGN_OR_RETURN(
        const CadChoice choice,
        ChooseCadModel(i, query.cad_id, query.category, packed->data(), cache, retrieve, models));
    MaskCut cut;
    if (query.refine && options_.cut_at_border) {
      absl::StatusOr<MaskCut> found = CutByBorder(query.mask, mask_options);
      if (!found.ok()) return QueryError(i, found.status().message());
      cut = *found;
    }
    for (const RetrievalHit& hit : choice.models) {
      DMASK_ASSIGN_OR_RETURN(MaskPoseAnswer answer,
                             AnswerWith(hit, choice.retrieved, packed->data(),
                                        query.refine ? options_.starts : 1, cache, options_));
      if (query.refine) {
        RefineTask task;
        task.query = i;
        task.mask = &query.mask;
        task.cut = cut;
        task.cad_id = answer.cad_id;
        if (use_prior) {
          const int64_t model = *cache.Find(answer.cad_id);
          if (!symmetries.count(model)) {
            DMASK_ASSIGN_OR_RETURN(symmetries[model], SilhouetteSymmetries(cache, model));
          }
          task.turns = symmetries[model];
        }
        for (const int start : answer.starts) {
          task.starts.emplace_back(grid.AzimuthCenter(start / grid.elevation_bins),
                                   grid.ElevationCenter(start % grid.elevation_bins));
        }
        tasks.push_back(std::move(task));
      }
      candidates[i].push_back(std::move(answer));
    }
  }

  DMASK_ASSIGN_OR_RETURN(std::vector<std::vector<RefinedStart>> refined,
                         RefineEach(tasks, cache, &meshes_, options_.refine, options_.threads));
  std::vector<size_t> next(queries.size(), 0);  // each query's next candidate
  for (size_t t = 0; t < tasks.size(); ++t) {
    MaskPoseAnswer& candidate = candidates[tasks[t].query][next[tasks[t].query]++];
    // Without a prior, LogRatio is 0: the fit is the IoU.
    const auto fit = [&](const RefinedPose& pose) {
      return pose.iou + options_.prior_weight * prior_.LogRatio(candidate.category,
                                                                pose.angles.azimuth_deg,
                                                                pose.angles.elevation_deg);
    };
    const std::optional<RefinedPose> pose = ChooseRefined(refined[t], fit, options_.start_margin);
    candidate.refined_starts = std::move(refined[t]);
    if (!pose) continue;
    candidate.refined_pose = *pose;
    candidate.fit = fit(*pose);
    candidate.refined = true;
  }
  std::vector<MaskPoseAnswer> answers;
  answers.reserve(queries.size());
  for (std::vector<MaskPoseAnswer>& mine : candidates) {
    // The best refined fit first (ties keep retrieval's order), unrefined
    // ones last: the answer, and with several retrieved models the rerank.
    std::stable_sort(mine.begin(), mine.end(), [](const auto& a, const auto& b) {
      return a.refined && (!b.refined || a.fit > b.fit);
    });
    answers.push_back(mine.front());
    MaskPoseAnswer& answer = answers.back();
    if (!answer.refined || !answer.cad_retrieved || mine.size() < 2) continue;
    for (const MaskPoseAnswer& candidate : mine) {
      if (candidate.refined) {
        answer.ranked.push_back({candidate.cad_id, candidate.instance, candidate.refined_pose.iou,
                                 candidate.fit, candidate.refined_starts});
      }
    }
  }
  return answers;
}

}  // namespace dmask
