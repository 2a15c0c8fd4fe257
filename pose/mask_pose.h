#pragma once

// Pose from an object mask alone, for users with a detector's mask and a CAD
// library but no photograph or no encoders: the CAD model (given, or
// retrieved for the mask), the D-mask view of it that best matches the mask
// (multi-scale template matching, index/template_matcher.h), and optionally
// render-and-compare refinement from that view's bin centres to continuous
// azimuth, elevation and in-plane angle (pose/refine.h). No network runs.
//
// Thread safe: Estimate() may run concurrently (each call has its own
// refiners; the mesh store is shared and locked).

#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "cache/cache.h"
#include "cache/model_meshes.h"
#include "dataset/view_prior.h"
#include "index/exact_retrieval.h"
#include "index/template_matcher.h"
#include "pose/refine.h"

namespace dmask {

struct MaskPoseQuery {
  cv::Mat mask;          // any size; grey ≥ 128 is the object (index/query_mask.h)
  std::string category;  // optional: retrieval looks only at this category
  std::string cad_id;    // optional: this CAD model of the cache, no retrieval
  bool refine = false;   // also the continuous angles
};

struct MaskPoseAnswer {
  std::string cad_id, instance, category;  // instance: Pix3dInstanceOf(cad_id)
  bool cad_retrieved = false;
  float score = 0;  // template-matching score of the chosen D-mask, in [0, 1]
  // The views refinement started from (view indices), best first.
  // With several candidate models: those of the chosen one.
  std::vector<int> starts;
  int azimuth_bin = 0, elevation_bin = 0;
  double azimuth_deg = 0, elevation_deg = 0;  // the bins' centres
  int dmask_view = 0;                         // GridSpec::ViewIndex of the bins
  bool refined = false;                       // when the query asked for refinement:
  RefinedPose refined_pose;                   // the continuous angles and their IoU
  // What the pose was chosen by: the IoU, plus MaskPoseOptions::prior_weight
  // times the view prior's log ratio at the pose when there is a prior.
  double fit = 0;
  // Each start's refined pose and its symmetric turns, in the order of
  // `starts`: the alternatives the answer was chosen from.
  std::vector<RefinedStart> refined_starts;
  // With a retrieved CAD model refined over several candidate models
  // (MaskPoseOptions::candidates): each refined candidate, the best-fitting
  // first (the answer's model; ties keep retrieval's order). This is
  // retrieval reranked by the refined fit. Empty otherwise.
  struct Candidate {
    std::string cad_id, instance;
    double iou = 0;                            // of its refined silhouette with the mask
    double fit = 0;                            // what it is ranked by (`fit` above)
    std::vector<RefinedStart> refined_starts;  // as above, for this model
  };
  std::vector<Candidate> ranked;
};

struct MaskPoseOptions {
  // Refinement as pose/refine.h has it, but with an elevation window of ±15°
  // (a mask's best D-mask is more often a bin off in elevation than the
  // two-stage answer) and the camera distance fitted (real photographs are
  // taken from 1.6 to 15 bounding-sphere radii, not the cache's 2.5). These
  // and the defaults below were chosen on the even-numbered real Pix3D
  // S1-test masks (bench/RESULTS.md "Real Pix3D").
  RefineOptions refine = [] {
    RefineOptions options;
    options.elevation_window = 15;
    options.fit_distance = true;
    return options;
  }();
  TemplateMatchOptions matching;  // for the CAD model's views
  int threads = 1;                // queries refined in parallel
  // A mask whose box touches the image border is cut there: refinement
  // compares it with renders cut the same way (PoseRefiner::Refine).
  bool cut_at_border = true;
  // Refinement starts from this many of the best-matching views, each at
  // least `start_separation` degrees from the others (the angle between the
  // directions they look from: silhouettes confuse front and back, and a
  // box's side with its top), and keeps the answer whose silhouette overlaps
  // the mask best.
  int starts = 4;
  double start_separation = 30;
  // A later start's answer replaces the first one's only when its fit is
  // higher by more than this. 0.05 when refinement started from two sides
  // (box-like models look the same from both); with the four starts above and
  // the view prior below, 0 did best.
  double start_margin = 0;
  // With a view prior (MaskPoseEstimator::Create), the fit that chooses among
  // starts and candidate models is IoU + prior_weight · the prior's log ratio
  // at the pose (dataset/view_prior.h), and each start's answer is also scored
  // turned by each of its model's silhouette symmetries (pose/symmetry.h):
  // a mask cannot tell those apart, the prior can. Without one, the fit is
  // the IoU.
  double prior_weight = 0.02;
  // With a retrieved CAD model and refinement: the best `candidates` models
  // (distinct instances) are each refined, and the one whose refined
  // silhouette overlaps the mask best is the answer. Look-alike models tie at
  // the D-masks' views; at the continuous pose the right one fits better.
  // Each candidate costs one more refinement.
  int candidates = 3;
  static constexpr int kMaxCandidates = 100;

  absl::Status Check() const;
};

class MaskPoseEstimator {
 public:
  // `prior`: how often each view of a category is photographed; empty, none.
  static absl::StatusOr<std::unique_ptr<MaskPoseEstimator>> Create(const MaskPoseOptions& options,
                                                                   ViewPrior prior = {});

  const MaskPoseOptions& options() const { return options_; }

  // Answers each query. A bad query (empty or unreadable mask, unknown CAD
  // model or category) fails the call with INVALID_ARGUMENT naming it
  // ("query 2: ..."); a CAD mesh that cannot be found again for refinement
  // fails it with that error.
  absl::StatusOr<std::vector<MaskPoseAnswer>> Estimate(const std::vector<MaskPoseQuery>& queries,
                                                       const CacheReader& cache,
                                                       const RetrieveFunction& retrieve) const;

 private:
  MaskPoseEstimator(const MaskPoseOptions& options, ViewPrior prior)
      : options_(options), prior_(std::move(prior)) {}

  const MaskPoseOptions options_;
  const ViewPrior prior_;
  mutable ModelMeshes meshes_{64};
};

}  // namespace dmask
