#pragma once

// The whole estimator for queries: an RGB image, the object's box and mask
// → the mid-level features (the encoders stage 1 was trained on, named and
// hashed in stage1.json), stage 1, the CAD model (given, or retrieved for
// the mask), stage 2 over stage 1's candidates, and the answer with
// everything that led to it.
//
// Load() reads a model folder once. Estimate() is thread safe (eval-mode
// modules under NoGradGuard); the cache and the retrieval come per call, so
// a server may swap them between calls.

#include <cstdint>
#include <functional>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "cache/cache.h"
#include "cache/model_meshes.h"
#include "index/exact_retrieval.h"
#include "midlevel/feature_extractor.h"
#include "pose/refine.h"
#include "pose/stage1.h"
#include "pose/stage2.h"

namespace dmask {

struct PoseQuery {
  cv::Mat3b image;       // 8-bit BGR: the whole image, or a crop around the object
  cv::Rect2d box;        // the object's box in `image`; empty: the box of `mask`
  cv::Mat1b mask;        // image-sized; nonzero = the object (a detector's mask)
  std::string category;  // optional: retrieval looks only at this category
  std::string cad_id;    // optional: this CAD model of the cache, no retrieval
  bool refine = false;   // also the continuous angles (render and compare, pose/refine.h)
};

struct PoseCandidate {
  int azimuth_bin = 0;
  double probability = 0;  // stage 1's
  double score = 0;        // stage 2's σ(logit)
};

struct PoseAnswer {
  int azimuth_bin = 0, elevation_bin = 0;
  double azimuth_deg = 0, elevation_deg = 0;                           // the bins' centres
  std::vector<double> azimuth_probabilities, elevation_probabilities;  // stage 1's
  std::vector<PoseCandidate> candidates;                               // stage 1's best first
  std::string cad_id, category;  // the CAD model stage 2 compared with
  bool cad_retrieved = false;
  double retrieval_score = 0;  // when retrieved
  int dmask_view = 0;          // the chosen D-mask: GridSpec::ViewIndex of the answer
  bool refined = false;        // when the query asked for refinement:
  RefinedPose refined_pose;    // the continuous angles and their silhouette's IoU
};

class PoseEstimator {
 public:
  // The model folder holds stage 1 and stage 2; `threads` for libtorch and
  // refinement.
  static absl::StatusOr<std::unique_ptr<PoseEstimator>> Load(const std::string& model_dir,
                                                             int threads);

  const GridSpec& grid() const { return grid_; }
  const std::string& model_dir() const { return model_dir_; }

  // Answers each query (one batch through the networks). A bad query fails
  // the whole call with INVALID_ARGUMENT naming it ("query 2: ..."); a query
  // asking for refinement whose CAD mesh cannot be found again (its source,
  // as the cache names it) fails it with that error.
  absl::StatusOr<std::vector<PoseAnswer>> Estimate(const std::vector<PoseQuery>& queries,
                                                   const CacheReader& cache,
                                                   const RetrieveFunction& retrieve) const;

 private:
  PoseEstimator() = default;

  std::string model_dir_;
  GridSpec grid_;
  double crop_margin_ = 0;  // model.json's "crop_margin", read by Load()
  std::vector<std::unique_ptr<FeatureExtractor>> encoders_;
  mutable Stage1Net stage1_{nullptr};
  mutable Stage2Net stage2_{nullptr};
  int candidates_ = 3;
  int threads_ = 1;
  RefineOptions refine_options_;
  mutable ModelMeshes meshes_{64};
};

}  // namespace dmask
