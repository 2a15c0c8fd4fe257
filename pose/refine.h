#pragma once

// Continuous pose by render and compare: from a binned answer, the azimuth,
// elevation and in-plane angle whose silhouette of the CAD model best
// overlaps the object's mask. Both are compared as D-masks (cropped to their
// box, centred, resampled to S×S), so only the view matters, not where the
// object lies or how large it is. The search is a grid around the start
// (azimuth × elevation, no in-plane turn), then a pattern search over all
// three angles (and, with fit_distance, the camera distance) whose steps
// halve when no move improves the overlap.
//
// The camera distance matters: a cropped silhouette does not depend on how
// far the object is, but its perspective does, and real photographs are taken
// from 1.6 to 15 bounding-sphere radii (real Pix3D S1 test, 5th to 95th
// percentile), not the cache's 2.5.

#include <cstddef>
#include <cstdint>
#include <functional>
#include <opencv2/core.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "cache/model_meshes.h"
#include "index/query_mask.h"
#include "renderer/camera.h"
#include "renderer/dmask_renderer.h"

namespace dmask {

struct RefineOptions {
  int mask_size = 64;  // S at which silhouettes are compared
  // The answer stays within the start ± window; the grid spans it in steps.
  double azimuth_window = 20;
  double azimuth_step = 10;
  double elevation_window = 5;
  double elevation_step = 5;
  double inplane_window = 15;  // the grid has no in-plane turn
  double inplane_step = 4;     // the pattern search's first in-plane step
  double final_step = 0.5;     // the search ends when the azimuth step falls below
  int max_renders = 250;       // and at the latest after this many silhouettes
  double distance = 2.5;       // camera distance in bounding-sphere radii, as the cache's
  // Also fit the distance (the search starts at `distance`), in steps of its
  // logarithm, within [min_distance, max_distance].
  bool fit_distance = false;
  double distance_step = 0.25;  // first step of ln(distance)
  double min_distance = 1.2, max_distance = 50;

  absl::Status Check() const;
};

struct RefinedPose {
  ViewAngles angles;    // azimuth in [0, 360), elevation in [−20, 89]
  double distance = 0;  // camera distance in bounding-sphere radii
  double iou = 0;       // of its silhouette with the object's mask
  int renders = 0;      // silhouettes rendered for it (ChooseRefined: for every start)
};

// Holds the renderer's scratch: one per thread. Not thread safe.
class PoseRefiner {
 public:
  explicit PoseRefiner(const RefineOptions& options);

  const RefineOptions& options() const { return options_; }

  // `query`: the object's mask normalized as a D-mask at options().mask_size
  // (index/query_mask.h NormalizeMask); `start`: the binned answer. `cut`:
  // the sides of the query's box that the image border cuts (its width and
  // height those of the box normalized); each render is then cut the same
  // way: its uncut edges are placed on the query's, at the scale an uncut
  // pair of edges gives (when both pairs are cut, the largest that fits), and
  // what lies beyond the cut edges is dropped.
  RefinedPose Refine(const ModelMesh& model, const uint8_t* query, double azimuth_deg,
                     double elevation_deg, const MaskCut& cut = MaskCut());
  // The overlap of one pose, with no search (renders = 1); arguments as
  // Refine's.
  RefinedPose Score(const ModelMesh& model, const uint8_t* query, const ViewAngles& angles,
                    double distance, const MaskCut& cut = MaskCut());

 private:
  void Begin(const ModelMesh& model, const MaskCut& cut);
  double Overlap(const ModelMesh& model, const uint8_t* query, const ViewAngles& angles,
                 double distance);

  const RefineOptions options_;
  DMaskRenderer renderer_;
  std::vector<uint8_t> rendered_;
  int renders_ = 0;
  // The query being refined: its cut, and the pixels of its box (packed).
  MaskCut cut_;
  std::vector<uint8_t> inside_box_;
};

// One query's refinement: its mask (grey ≥ 128, any size), the CAD model of
// the cache to render, and the views to start from (azimuth, elevation in
// degrees; the first is the answer to beat).
struct RefineTask {
  size_t query = 0;  // the query it answers, named in errors
  const cv::Mat* mask = nullptr;
  MaskCut cut;  // of the image the mask was cut from, sizes those of `mask`'s box
  std::string cad_id;
  std::vector<std::pair<double, double>> starts;  // empty: not refined
  // Azimuth turns (degrees) at which each start's answer is also scored: the
  // model's silhouette symmetries (pose/symmetry.h).
  std::vector<double> turns;
};

// What one start gave: the refined pose, and that pose turned by each of the
// task's turns (scored, not refined; in the task's order).
struct RefinedStart {
  RefinedPose refined;
  std::vector<RefinedPose> turned;
};

// Refines every task that has starts, on `threads` threads (one refiner
// each), from each start in turn: per task, one RefinedStart per start, in
// order (none for a task without starts). The meshes come from `meshes` (the
// cache's sources). Errors name the task's query ("query N: ...").
absl::StatusOr<std::vector<std::vector<RefinedStart>>> RefineEach(
    const std::vector<RefineTask>& tasks, const CacheReader& cache, ModelMeshes* meshes,
    const RefineOptions& options, int threads);

// The pose kept from one task's starts, by `fit` (higher is better): each
// start's best pose (its refined one, or a turn that fits better), the first
// start's kept unless a later start's fits better by more than `margin`.
// Its `renders` are those of all the starts. nullopt when there are none.
std::optional<RefinedPose> ChooseRefined(const std::vector<RefinedStart>& starts,
                                         const std::function<double(const RefinedPose&)>& fit,
                                         double margin);

// The angle of the rotation between two views' cameras (the geodesic distance
// of Pose-from-Shape's metric), in [0, 180].
double RotationErrorDegrees(const ViewAngles& a, const ViewAngles& b);

}  // namespace dmask
