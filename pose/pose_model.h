#pragma once

// A pose model for queries with a photograph: what a server or any other
// caller needs to ask one, without the networks behind it. The two-stage
// model (posenet/pose_estimator.h) is the one implementation; it links
// libtorch, and this header does not, so that serving (server/) builds and
// starts without it and is handed a model by whoever loaded one.

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "cache/cache.h"
#include "index/exact_retrieval.h"
#include "pose/refine.h"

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

// How a pose model answers: what a loader takes (dmask serve --model).
struct PoseModelOptions {
  int threads = 1;  // for the networks and for refinement; >= 1
  // Test-time mirroring: stage 1 also reads each crop mirrored left-right and
  // answers the mean of the two (AverageMirrored, posenet/stage1.h). Chosen on
  // the heldout set (bench/RESULTS.md, "Test-time mirroring"); it runs the
  // encoders and stage 1 twice.
  bool mirror = true;

  absl::Status Check() const;
};

// Thread safe: Estimate() may run concurrently.
class PoseModel {
 public:
  virtual ~PoseModel() = default;

  // The folder the model was loaded from.
  virtual const std::string& model_dir() const = 0;

  // Answers each query (one batch through the networks). A bad query fails
  // the whole call with INVALID_ARGUMENT naming it ("query 2: ..."); a query
  // asking for refinement whose CAD mesh cannot be found again (its source,
  // as the cache names it) fails it with that error. The cache and the
  // retrieval come per call, so a server may swap them between calls.
  virtual absl::StatusOr<std::vector<PoseAnswer>> Estimate(
      const std::vector<PoseQuery>& queries, const CacheReader& cache,
      const RetrieveFunction& retrieve) const = 0;
};

}  // namespace dmask
