// Real Pix3D, end to end: the S1-test annotations with their real masks and
// the real CAD models (a Pix3D root holding mask/ and model/, see
// docs/datasets.md), through what dmask offers for a mask:
//  - the geometry check: the annotated model rendered at the annotated camera
//    (K, rot_mat, trans_mat) against the real mask, IoU;
//  - retrieval (category given): the index, the exact search (the paper's
//    template matching over every D-mask of the category) and a plain IoU
//    nearest neighbour over the same D-masks; instance top-1 / top-5 (the
//    per-image variants of a Pix3D instance count as that instance), and
//    whether the top hit's view has the right azimuth bin (the spec's overlap
//    rule) and elevation bin;
//  - pose from the mask (pose/mask_pose.h) with the annotated CAD model and
//    with the retrieved one: rotation error of the best view's bin centres and
//    of the refined angles, Acc@π/6, and how often the answer is the
//    front/back flip (azimuth off by 180° ± 45°), and the error up to the
//    annotated model's silhouette symmetries (turns about the up axis that
//    leave its D-masks the same: symmetric_error).
// One JSON line per sample to --out; samples whose mask or model the root
// lacks are counted and listed. Timed per-query costs (decode + normalize +
// index retrieval) on one thread over --timed samples.
//
//   dmask_real_pix3d_bench --root PIX3D --annotations S1.json --cache C [--index I]
//       --out samples.jsonl [--threads 2] [--limit N] [--timed 200] [--no-exact]
//
// For choosing settings on one split: --split even|odd|all and --stride N
// (every Nth sample of it); --pose-only, --retrieval-only, --timing-only;
// the mask-alone pose's options --starts, --start-separation, --start-margin, --azimuth-window,
// --elevation-window, --distance, --fit-distance 0|1, --cut 0|1,
// --candidates N, --view-prior TSV (a camera table of other samples) and
// --prior-weight W (also index_prior: the index with the prior,
// --retrieval-prior-weight W), the index's --shortlist N, --backend B and --auto-exact-limit N
// (index/neighbour_search.h); --fine-cache F[,F...] (fine_rerank: the index's
// answer, with the view prior when there is one, reranked on finer D-masks,
// index/fine_rerank.h; --fine-candidates N, --fine-prior-weight W, and the
// timed queries again through it); --retrieved-pose-only (retrieval, without the
// exact search, and the pose with the retrieved model only); and
// --diagnose, which also refines from the annotated view (truth_start: is a
// failure the search's or the objective's?) and from each start of the
// annotated model's answer alone (each_start).

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <set>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "bench/bench_util.h"
#include "cache/cache.h"
#include "cache/model_meshes.h"
#include "dataset/pix3d.h"
#include "dataset/view_prior.h"
#include "index/exact_retrieval.h"
#include "index/fine_rerank.h"
#include "index/gallery.h"
#include "index/mask_index.h"
#include "index/query_mask.h"
#include "pose/mask_pose.h"
#include "pose/refine.h"
#include "pose/symmetry.h"
#include "renderer/camera.h"
#include "renderer/library.h"
#include "renderer/mask.h"
#include "util/file.h"
#include "util/object_mask.h"
#include "util/parallel.h"
#include "util/progress.h"
#include "util/status.h"

namespace dmask {
namespace {

// The IoU baseline: every D-mask of the category against the query, both as
// the cache's S×S masks.
class IouBaseline {
 public:
  explicit IouBaseline(const CacheReader& cache) : cache_(cache) {
    const size_t bytes = static_cast<size_t>(cache.options().mask_bytes());
    const GridSpec& grid = cache.options().grid;
    for (int64_t m = 0; m < cache.model_count(); ++m) {
      for (int v = 0; v < grid.views(); ++v) {
        const uint8_t* packed = *cache.Mask(m, v);
        Entry entry;
        entry.model = m;
        entry.view = v;
        entry.bits.assign(packed, packed + bytes);
        by_category_[cache.model(m).category].push_back(std::move(entry));
      }
    }
  }

  // Best first, each instance once, at most `top`.
  std::vector<std::pair<int64_t, int>> Rank(const std::vector<uint8_t>& query,
                                            const std::string& category, size_t top) const {
    const std::vector<Entry>& entries = by_category_.at(category);
    std::vector<std::pair<double, size_t>> scored(entries.size());
    for (size_t i = 0; i < entries.size(); ++i) {
      // The query is never empty, so the union is not either.
      scored[i] = {PackedMaskIou(query.data(), entries[i].bits.data(), query.size()), i};
    }
    std::sort(scored.begin(), scored.end(), [](const auto& a, const auto& b) {
      return a.first != b.first ? a.first > b.first : a.second < b.second;
    });
    std::vector<std::pair<int64_t, int>> out;
    std::set<std::string> seen;
    for (const auto& [score, i] : scored) {
      if (out.size() >= top) break;
      if (seen.insert(Pix3dInstanceOf(cache_.model(entries[i].model).id)).second) {
        out.emplace_back(entries[i].model, entries[i].view);
      }
    }
    return out;
  }

 private:
  struct Entry {
    int64_t model = 0;
    int view = 0;
    std::vector<uint8_t> bits;
  };
  const CacheReader& cache_;
  std::map<std::string, std::vector<Entry>> by_category_;
};

// The annotated model at the annotated camera against the real mask, both at
// the image scaled so that its larger side is at most 640 pixels.
absl::StatusOr<double> GeometryIou(const Pix3dSample& sample, const CachedModel& model,
                                   const ModelMesh& mesh, const cv::Mat& mask) {
  const double k = std::min(1.0, 640.0 / std::max(sample.width, sample.height));
  Intrinsics intrinsics = IntrinsicsFromPix3d(sample.focal_px * k, sample.cx * k, sample.cy * k,
                                              static_cast<int>(std::lround(sample.width * k)),
                                              static_cast<int>(std::lround(sample.height * k)));
  // The annotation poses the model as its file has it; the cache's mesh is
  // normalized, x_norm = (x − c)·s, so x_cam = (R·x_norm + s·(R·c + t)) / s,
  // and a projection does not see the common factor 1/s.
  Extrinsics extrinsics;
  extrinsics.rotation = sample.rotation;
  extrinsics.translation = model.normalization.scale *
                           (sample.rotation * model.normalization.center + sample.translation);
  DMASK_ASSIGN_OR_RETURN(const RenderedImages rendered,
                         mesh.caster->Render(CameraFromExtrinsics(extrinsics), intrinsics, false));
  cv::Mat grey = mask;
  if (grey.channels() != 1) cv::cvtColor(mask, grey, cv::COLOR_BGR2GRAY);
  cv::Mat1b real;
  cv::resize(grey >= kObjectGreyLevel, real, rendered.silhouette.size(), 0, 0, cv::INTER_AREA);
  const cv::Mat1b a = real >= kObjectGreyLevel, b = rendered.silhouette > 0;
  const double inter = cv::countNonZero(a & b), uni = cv::countNonZero(a | b);
  return uni > 0 ? inter / uni : 0.0;
}

// `azimuth_deg`, `elevation_deg`: the top hit's view (a grid hit's bin
// centres, or refined angles), judged in the spec's 9 × 5 grid (`labels`),
// so that a cache on a finer grid is scored as the shipped one is.
nlohmann::json RetrievalJson(const std::vector<std::string>& instances, double azimuth_deg,
                             double elevation_deg, const std::string& truth,
                             const PoseLabels& labels) {
  const GridSpec spec;
  const int spec_azimuth = spec.AzimuthBin(azimuth_deg);
  const int spec_elevation = spec.ElevationBin(elevation_deg);
  const bool top1 = !instances.empty() && instances[0] == truth;
  const auto first5 = instances.begin() + std::min<size_t>(5, instances.size());
  const bool top5 = std::find(instances.begin(), first5, truth) != first5;
  const bool azimuth =
      std::find(labels.accepted_azimuth_bins.begin(), labels.accepted_azimuth_bins.end(),
                spec_azimuth) != labels.accepted_azimuth_bins.end();
  return {{"top1", top1},
          {"top5", top5},
          {"azimuth", azimuth},
          {"elevation", spec_elevation == labels.elevation_bin},
          {"azimuth_deg", azimuth_deg},
          {"elevation_deg", elevation_deg},
          {"first", instances.empty() ? "" : instances[0]}};
}

// A grid hit's view: its bins' centres.
nlohmann::json RetrievalJson(const GridSpec& grid, const std::vector<std::string>& instances,
                             int azimuth_bin, int elevation_bin, const std::string& truth,
                             const PoseLabels& labels) {
  return RetrievalJson(instances, grid.AzimuthCenter(azimuth_bin),
                       grid.ElevationCenter(elevation_bin), truth, labels);
}

// Each start's refined pose and its symmetric turns: [{azimuth, elevation,
// iou, turned: [{azimuth, elevation, iou}]}], so that the choice among them
// can be studied without refining again.
nlohmann::json StartsJson(const std::vector<RefinedStart>& starts) {
  auto pose_json = [](const RefinedPose& pose) {
    return nlohmann::json{{"azimuth_deg", pose.angles.azimuth_deg},
                          {"elevation_deg", pose.angles.elevation_deg},
                          {"iou", pose.iou}};
  };
  nlohmann::json json = nlohmann::json::array();
  for (const RefinedStart& start : starts) {
    nlohmann::json entry = pose_json(start.refined);
    entry["turned"] = nlohmann::json::array();
    for (const RefinedPose& turned : start.turned) entry["turned"].push_back(pose_json(turned));
    json.push_back(entry);
  }
  return json;
}

// `symmetries`: the annotated model's (SilhouetteSymmetries); the error up to
// them is the least over the truth turned by each.
nlohmann::json PoseJson(const MaskPoseAnswer& answer, const ViewAngles& truth,
                        const std::vector<double>& symmetries) {
  ViewAngles binned;
  binned.azimuth_deg = answer.azimuth_deg;
  binned.elevation_deg = answer.elevation_deg;
  const double azimuth_error =
      AzimuthDistance(answer.refined_pose.angles.azimuth_deg, truth.azimuth_deg);
  double symmetric_error = RotationErrorDegrees(answer.refined_pose.angles, truth);
  for (const double turn : symmetries) {
    ViewAngles turned = truth;
    turned.azimuth_deg = std::fmod(truth.azimuth_deg + turn, 360.0);
    symmetric_error =
        std::min(symmetric_error, RotationErrorDegrees(answer.refined_pose.angles, turned));
  }
  return {{"binned_error", RotationErrorDegrees(binned, truth)},
          {"refined_error", RotationErrorDegrees(answer.refined_pose.angles, truth)},
          {"symmetric_error", symmetric_error},
          {"refined_azimuth_error", azimuth_error},
          {"flip", azimuth_error >= 135},
          {"iou", answer.refined_pose.iou},
          {"fit", answer.fit},
          {"refined_starts", StartsJson(answer.refined_starts)},
          {"distance", answer.refined_pose.distance},
          {"starts", answer.starts},
          {"renders", answer.refined_pose.renders},
          {"instance", answer.instance}};
}

int Main(int argc, char** argv) {
  const Args args = ParseArgsOrExit(argc, argv,
                                    {"root",
                                     "annotations",
                                     "cache",
                                     "index",
                                     "out",
                                     "threads",
                                     "limit",
                                     "timed",
                                     "split",
                                     "stride",
                                     "starts",
                                     "start-separation",
                                     "azimuth-window",
                                     "elevation-window",
                                     "distance",
                                     "start-margin",
                                     "fit-distance",
                                     "cut",
                                     "candidates",
                                     "shortlist",
                                     "backend",
                                     "auto-exact-limit",
                                     "view-prior",
                                     "prior-weight",
                                     "retrieval-prior-weight",
                                     "fine-cache",
                                     "fine-candidates",
                                     "fine-prior-weight"},
                                    {"no-exact", "pose-only", "retrieval-only",
                                     "retrieved-pose-only", "timing-only", "diagnose"});
  for (const char* required : {"root", "annotations", "cache", "out"}) {
    if (!args.Has(required)) {
      std::cerr << "usage: dmask_real_pix3d_bench --root PIX3D --annotations S1.json --cache C "
                   "--out samples.jsonl [--index I] [--threads 2] [--limit N] [--timed 200] "
                   "[--no-exact] (more: the comment at the top of real_pix3d_bench.cc)\n";
      return 2;
    }
  }
  const std::string root = args.Get("root");
  const int threads = OrExit(args.GetInt("threads", HardwareThreads(), 1, 256));
  const int64_t limit = OrExit(args.GetInt("limit", 1 << 30, 1, 1 << 30));
  const int timed = OrExit(args.GetInt("timed", 200, 0, 100000));
  const Pix3dSplit split = OrExit(ParsePix3dSplit(args.Get("split", "all")));
  const int stride = OrExit(args.GetInt("stride", 1, 1, 1000));
  const auto cache = OrExit(CacheReader::Open(args.Get("cache")));
  MaskIndexOptions index_options;
  index_options.shortlist = OrExit(args.GetInt("shortlist", index_options.shortlist, 1, 100000));
  index_options.search.backend = args.Get("backend", index_options.search.backend);
  index_options.search.auto_exact_limit =
      OrExit(args.GetInt("auto-exact-limit", index_options.search.auto_exact_limit, 0, 1 << 30));
  const auto index = OrExit(MaskIndex::LoadForCache(
      args.Get("index", DefaultIndexPath(cache->path())), *cache, index_options));
  const GridSpec& grid = cache->options().grid;
  std::vector<Pix3dSample> all = OrExit(ReadPix3dAnnotations(args.Get("annotations")));

  // Samples whose mask and model the root holds.
  std::vector<Pix3dSample> samples;
  std::map<std::string, int> missing;
  for (Pix3dSample& sample : all) {
    if (!FileExists(root + "/" + sample.mask)) {
      ++missing["mask file absent"];
    } else if (!cache->Find(sample.model)) {
      ++missing[FileExists(root + "/" + sample.model) ? "model not in the cache"
                                                      : "model file absent"];
    } else if (static_cast<int64_t>(samples.size()) < limit) {
      samples.push_back(std::move(sample));
    }
  }
  // The split, then every stride-th sample of it.
  std::vector<Pix3dSample> kept;
  int64_t seen = 0;
  for (Pix3dSample& sample : samples) {
    if (!InSplit(sample, split)) continue;
    if (seen++ % stride == 0) kept.push_back(std::move(sample));
  }
  samples = std::move(kept);
  // Grouped by model, so that the mesh store keeps what the next samples need.
  std::stable_sort(samples.begin(), samples.end(),
                   [](const Pix3dSample& a, const Pix3dSample& b) { return a.model < b.model; });
  std::cerr << samples.size() << " of " << all.size() << " samples have their mask and model";
  for (const auto& [reason, count] : missing) std::cerr << "; " << count << " " << reason;
  std::cerr << "\n";

  const Gallery& gallery = index->gallery();
  const IouBaseline iou_baseline(*cache);
  std::map<std::string, std::vector<double>> symmetries_of;  // by annotated model
  for (const Pix3dSample& sample : samples) {
    if (!symmetries_of.count(sample.model)) {
      symmetries_of[sample.model] =
          OrExit(SilhouetteSymmetries(*cache, *cache->Find(sample.model)));
    }
  }
  MaskPoseOptions pose_options;
  pose_options.starts = OrExit(args.GetInt("starts", pose_options.starts, 1, 9));
  pose_options.start_separation =
      OrExit(args.GetDouble("start-separation", pose_options.start_separation, 0, 180));
  pose_options.refine.azimuth_window =
      OrExit(args.GetDouble("azimuth-window", pose_options.refine.azimuth_window, 0, 180));
  pose_options.refine.elevation_window =
      OrExit(args.GetDouble("elevation-window", pose_options.refine.elevation_window, 0, 90));
  pose_options.start_margin =
      OrExit(args.GetDouble("start-margin", pose_options.start_margin, 0, 1));
  pose_options.refine.distance =
      OrExit(args.GetDouble("distance", pose_options.refine.distance, 1.1, 100));
  pose_options.refine.fit_distance =
      OrExit(args.GetInt("fit-distance", pose_options.refine.fit_distance, 0, 1)) == 1;
  pose_options.cut_at_border = OrExit(args.GetInt("cut", pose_options.cut_at_border, 0, 1)) == 1;
  pose_options.candidates =
      OrExit(args.GetInt("candidates", pose_options.candidates, 1, 5));  // the bench retrieves 5
  pose_options.prior_weight =
      OrExit(args.GetDouble("prior-weight", pose_options.prior_weight, 0, 100));
  // The view prior: a camera table (dmask dataset stats --split even
  // --cameras-out TSV), of samples other than those judged.
  const ViewPrior prior =
      args.Has("view-prior") ? OrExit(ViewPrior::Read(args.Get("view-prior"))) : ViewPrior();
  const auto estimator = OrExit(MaskPoseEstimator::Create(pose_options, prior));
  const double retrieval_prior_weight =
      OrExit(args.GetDouble("retrieval-prior-weight", RetrievalRequest().prior_weight, 0, 100));
  // A request as `dmask retrieve --view-prior` asks it (unchanged without a prior).
  const auto with_prior = [&](RetrievalRequest request) {
    if (!prior.empty()) {
      request.view_prior = &prior;
      request.prior_weight = retrieval_prior_weight;
    }
    return request;
  };
  ModelMeshes meshes(64);
  const QueryMaskOptions mask_options;
  // The fine rerank (index/fine_rerank.h): --fine-cache F[,F...].
  std::unique_ptr<FineReranker> fine_reranker;
  if (args.Has("fine-cache")) {
    FineRerankOptions fine_options;
    fine_options.candidates =
        OrExit(args.GetInt("fine-candidates", fine_options.candidates, 1, 100));
    fine_options.prior_weight =
        OrExit(args.GetDouble("fine-prior-weight", fine_options.prior_weight, 0, 100));
    fine_reranker = OrExit(FineReranker::Create(
        index->gallery(), absl::StrSplit(args.Get("fine-cache"), ','), fine_options));
  }

  std::ofstream out(args.Get("out"));
  std::vector<nlohmann::json> lines(samples.size());
  std::optional<ProgressBar> progress(std::in_place, "real pix3d",
                                      static_cast<int64_t>(samples.size()));
  const Clock::time_point start = Clock::now();
  const int64_t measured = args.Has("timing-only") ? 0 : static_cast<int64_t>(samples.size());
  ParallelFor(measured, threads, [&](int64_t s, int) {
    const Pix3dSample& sample = samples[static_cast<size_t>(s)];
    nlohmann::json json = {{"mask", sample.mask},
                           {"model", sample.model},
                           {"category", sample.category},
                           {"truncated", sample.truncated},
                           {"occluded", sample.occluded || sample.slightly_occluded},
                           {"truth",
                            {{"azimuth_deg", sample.angles.azimuth_deg},
                             {"elevation_deg", sample.angles.elevation_deg},
                             {"inplane_deg", sample.angles.inplane_deg}}}};
    json["even"] = InSplit(sample, Pix3dSplit::kEven);
    // The box touching the image border: the mask is truncated.
    json["at_border"] = sample.bbox[0] <= 1 || sample.bbox[1] <= 1 ||
                        sample.bbox[2] >= sample.width - 1 || sample.bbox[3] >= sample.height - 1;
    absl::StatusOr<cv::Mat> mask = ReadMaskImage(root + "/" + sample.mask, mask_options);
    absl::StatusOr<std::vector<uint8_t>> query =
        mask.ok() ? NormalizeMask(*mask, mask_options) : mask.status();
    if (!query.ok()) {
      json["error"] = std::string(query.status().message());
      lines[static_cast<size_t>(s)] = json;
      progress->Advance();
      return;
    }
    const std::string truth = Pix3dInstanceOf(sample.model);
    json["instance"] = truth;
    const PoseLabels labels = LabelsFor(sample.angles, GridSpec());
    const CachedModel& model = cache->model(*cache->Find(sample.model));
    const std::vector<double>& symmetries = symmetries_of.at(sample.model);
    json["symmetries"] = symmetries;
    absl::StatusOr<std::shared_ptr<const ModelMesh>> mesh = meshes.Get(model);
    if (mesh.ok() && sample.has_camera()) {
      absl::StatusOr<double> iou = GeometryIou(sample, model, **mesh, *mask);
      if (iou.ok()) json["geometry_iou"] = *iou;
      // The camera's distance from the model's centre, in bounding-sphere radii.
      json["truth"]["distance"] =
          (model.normalization.scale *
           (sample.rotation * model.normalization.center + sample.translation))
              .norm();
    }

    const bool pose_only = args.Has("pose-only");
    const bool retrieved_pose_only = args.Has("retrieved-pose-only");
    RetrievalRequest request;
    request.packed_query = query->data();
    request.mask_size = cache->options().mask_size;
    request.category = sample.category;
    request.top_k = 5;
    auto instances_of = [](const RetrievalResult& result) {
      std::vector<std::string> instances;
      for (const RetrievalHit& hit : result.per_model) instances.push_back(hit.instance);
      return instances;
    };
    absl::StatusOr<RetrievalResult> indexed = index->Retrieve(request);
    if (!pose_only && indexed.ok() && !indexed->hits.empty()) {
      json["index"] = RetrievalJson(grid, instances_of(*indexed), indexed->hits[0].azimuth_bin,
                                    indexed->hits[0].elevation_bin, truth, labels);
    }
    if (!pose_only && !prior.empty()) {
      // Retrieval alone with the view prior (the pose's candidates come from
      // the plain order above; the pose weighs the prior itself).
      const absl::StatusOr<RetrievalResult> found = index->Retrieve(with_prior(request));
      if (found.ok() && !found->hits.empty()) {
        json["index_prior"] = RetrievalJson(grid, instances_of(*found), found->hits[0].azimuth_bin,
                                            found->hits[0].elevation_bin, truth, labels);
      }
    }
    // The query as `dmask retrieve --fine-cache` answers it: with the view
    // prior when there is one.
    if (fine_reranker) {
      const Clock::time_point fine_start = Clock::now();
      absl::StatusOr<FineRerankResult> reranked = fine_reranker->Retrieve(
          with_prior(request), *CutByBorder(*mask, mask_options),
          [&](const RetrievalRequest& asked) { return index->Retrieve(asked); });
      if (reranked.ok()) {
        std::vector<std::string> instances;
        for (const RetrievalHit& hit : reranked->models) instances.push_back(hit.instance);
        json["fine_rerank"] = RetrievalJson(instances, reranked->views[0].azimuth_deg,
                                            reranked->views[0].elevation_deg, truth, labels);
        json["fine_rerank"]["ms"] = Seconds(fine_start) * 1e3;
      } else {
        json["fine_rerank_error"] = std::string(reranked.status().message());
      }
    }
    if (!pose_only) {
      // The shortlist's own order: the descriptor's nearest first.
      absl::StatusOr<std::vector<int64_t>> shortlist = index->Shortlist(request);
      if (shortlist.ok() && !shortlist->empty()) {
        std::vector<ScoredEntry> scored;
        for (size_t i = 0; i < shortlist->size(); ++i) {
          scored.push_back({(*shortlist)[i], -static_cast<float>(i)});
        }
        const RetrievalResult ranked = RankScoredEntries(gallery, scored, 5);
        json["descriptor"] = RetrievalJson(grid, instances_of(ranked), ranked.hits[0].azimuth_bin,
                                           ranked.hits[0].elevation_bin, truth, labels);
      }
    }
    if (!pose_only && !retrieved_pose_only && !args.Has("no-exact")) {
      absl::StatusOr<RetrievalResult> exact =
          RetrieveExact(gallery, request, MaskIndexOptions().matching, 1);
      if (exact.ok() && !exact->hits.empty()) {
        json["exact"] = RetrievalJson(grid, instances_of(*exact), exact->hits[0].azimuth_bin,
                                      exact->hits[0].elevation_bin, truth, labels);
      }
    }
    const auto ranked = pose_only ? std::vector<std::pair<int64_t, int>>()
                                  : iou_baseline.Rank(*query, sample.category, 5);
    std::vector<std::string> iou_instances;
    iou_instances.reserve(ranked.size());
    for (const auto& [m, v] : ranked) iou_instances.push_back(Pix3dInstanceOf(cache->model(m).id));
    if (!ranked.empty()) {
      json["iou"] = RetrievalJson(grid, iou_instances, ranked[0].second / grid.elevation_bins,
                                  ranked[0].second % grid.elevation_bins, truth, labels);
    }

    // Pose from the mask, with the annotated and with the retrieved model (the
    // index's answer above: its best hit is what a top-1 request gets).
    const RetrieveFunction retrieved = [&](const RetrievalRequest&) { return indexed; };
    for (const bool given : {true, false}) {
      if ((pose_only && !given) || (retrieved_pose_only && given) || args.Has("retrieval-only")) {
        continue;
      }
      MaskPoseQuery pose_query;
      pose_query.mask = *mask;
      pose_query.category = sample.category;
      if (given) pose_query.cad_id = sample.model;
      pose_query.refine = true;
      const Clock::time_point pose_start = Clock::now();
      absl::StatusOr<std::vector<MaskPoseAnswer>> answer =
          estimator->Estimate({pose_query}, *cache, retrieved);
      if (answer.ok()) {
        nlohmann::json pose = PoseJson(answer->front(), sample.angles, symmetries);
        // On this sample's one thread: the refinement's cost, without retrieval.
        pose["ms"] = Seconds(pose_start) * 1e3;
        pose["refined_angles"] = {
            {"azimuth_deg", answer->front().refined_pose.angles.azimuth_deg},
            {"elevation_deg", answer->front().refined_pose.angles.elevation_deg},
            {"inplane_deg", answer->front().refined_pose.angles.inplane_deg}};
        json[given ? "pose_given" : "pose_retrieved"] = pose;
        if (!given && indexed.ok()) {
          // Retrieval reranked by the refined fit: the refined candidates,
          // best-fitting first, then the index's other instances in its
          // order; the top hit's view is the refined pose.
          std::vector<std::string> reranked;
          nlohmann::json candidates = nlohmann::json::array();
          for (const MaskPoseAnswer::Candidate& candidate : answer->front().ranked) {
            reranked.push_back(candidate.instance);
            candidates.push_back({{"instance", candidate.instance},
                                  {"iou", candidate.iou},
                                  {"fit", candidate.fit},
                                  {"starts", StartsJson(candidate.refined_starts)}});
          }
          json["pose_retrieved"]["ranked"] = candidates;
          if (reranked.empty()) reranked.push_back(answer->front().instance);
          for (const std::string& instance : instances_of(*indexed)) {
            if (std::find(reranked.begin(), reranked.end(), instance) == reranked.end()) {
              reranked.push_back(instance);
            }
          }
          const ViewAngles& refined = answer->front().refined_pose.angles;
          json["refined_rerank"] =
              RetrievalJson(reranked, refined.azimuth_deg, refined.elevation_deg, truth, labels);
        }
      } else {
        json[given ? "pose_given_error" : "pose_retrieved_error"] =
            std::string(answer.status().message());
      }
    }
    if (args.Has("diagnose")) {
      // Refinement started at the annotated view: how well the objective
      // scores the truth's neighbourhood.
      PoseRefiner refiner(pose_options.refine);
      const MaskCut cut =
          pose_options.cut_at_border ? *CutByBorder(*mask, mask_options) : MaskCut();
      QueryMaskOptions small = mask_options;
      small.mask_size = pose_options.refine.mask_size;
      const std::vector<uint8_t> packed = *NormalizeMask(*mask, small);
      const RefinedPose from_truth = refiner.Refine(
          **mesh, packed.data(), sample.angles.azimuth_deg, sample.angles.elevation_deg, cut);
      json["truth_start"] = {{"iou", from_truth.iou},
                             {"error", RotationErrorDegrees(from_truth.angles, sample.angles)}};
      // Each start of the annotated model's answer refined alone: was a
      // start near the truth, and what did it reach?
      if (json.contains("pose_given")) {
        nlohmann::json each = nlohmann::json::array();
        for (const int view : json["pose_given"]["starts"]) {
          const RefinedPose from_start =
              refiner.Refine(**mesh, packed.data(), grid.AzimuthCenter(view / grid.elevation_bins),
                             grid.ElevationCenter(view % grid.elevation_bins), cut);
          each.push_back({{"iou", from_start.iou},
                          {"error", RotationErrorDegrees(from_start.angles, sample.angles)}});
        }
        json["each_start"] = each;
      }
    }
    lines[static_cast<size_t>(s)] = json;
    progress->Advance();
  });
  progress.reset();
  const double seconds = Seconds(start);
  for (int64_t s = 0; s < measured; ++s) out << lines[static_cast<size_t>(s)].dump() << "\n";

  // Timed: decode + normalize + index retrieval, one query at a time; with
  // --fine-cache, also with the border's cut and the fine rerank.
  // Both, by the mask's size: about 1 megapixel (0.8–1.25), and over 1.25.
  std::vector<double> decode_ms, retrieve_ms, megapixel_ms, larger_ms, fine_megapixel_ms;
  for (int i = 0; i < timed && i < static_cast<int>(samples.size()); ++i) {
    const Pix3dSample& sample = samples[static_cast<size_t>(i) * samples.size() /
                                        static_cast<size_t>(std::min<int64_t>(
                                            timed, static_cast<int64_t>(samples.size())))];
    const Clock::time_point t0 = Clock::now();
    absl::StatusOr<cv::Mat> mask = ReadMaskImage(root + "/" + sample.mask, mask_options);
    absl::StatusOr<std::vector<uint8_t>> query =
        mask.ok() ? NormalizeMask(*mask, mask_options) : mask.status();
    decode_ms.push_back(Seconds(t0) * 1e3);
    if (!query.ok()) continue;
    RetrievalRequest request;
    request.packed_query = query->data();
    request.mask_size = cache->options().mask_size;
    request.category = sample.category;
    request.top_k = 5;
    const Clock::time_point t1 = Clock::now();
    (void)index->Retrieve(request);
    retrieve_ms.push_back(Seconds(t1) * 1e3);
    const double megapixels = static_cast<double>(sample.width) * sample.height / 1e6;
    const bool about_a_megapixel = megapixels >= 0.8 && megapixels <= 1.25;
    if (megapixels >= 0.8)
      (about_a_megapixel ? megapixel_ms : larger_ms).push_back(Seconds(t0) * 1e3);
    if (fine_reranker && about_a_megapixel) {
      // The query again as `dmask retrieve --fine-cache [--view-prior]` answers it.
      const Clock::time_point t2 = Clock::now();
      absl::StatusOr<cv::Mat> image = ReadMaskImage(root + "/" + sample.mask, mask_options);
      if (!image.ok()) continue;
      const absl::StatusOr<std::vector<uint8_t>> normalized = NormalizeMask(*image, mask_options);
      const absl::StatusOr<MaskCut> cut = CutByBorder(*image, mask_options);
      if (!normalized.ok() || !cut.ok()) continue;
      request.packed_query = normalized->data();
      (void)fine_reranker->Retrieve(with_prior(request), *cut, [&](const RetrievalRequest& asked) {
        return index->Retrieve(asked);
      });
      fine_megapixel_ms.push_back(Seconds(t2) * 1e3);
    }
  }
  nlohmann::json summary = {{"samples", samples.size()},
                            {"annotations", all.size()},
                            {"missing", missing},
                            {"seconds", seconds},
                            {"threads", threads},
                            {"decode_ms_p50", Percentile(decode_ms, 0.5)},
                            {"retrieve_ms_p50", Percentile(retrieve_ms, 0.5)},
                            {"retrieve_ms_p99", Percentile(retrieve_ms, 0.99)},
                            {"megapixel_queries", megapixel_ms.size()},
                            {"megapixel_query_ms_p50", Percentile(megapixel_ms, 0.5)},
                            {"fine_megapixel_query_ms_p50", Percentile(fine_megapixel_ms, 0.5)},
                            {"larger_queries", larger_ms.size()},
                            {"larger_query_ms_p50", Percentile(larger_ms, 0.5)}};
  std::cout << summary.dump() << "\n";
  return 0;
}

}  // namespace
}  // namespace dmask

int main(int argc, char** argv) { return dmask::RunReportingExceptions(argc, argv, dmask::Main); }
