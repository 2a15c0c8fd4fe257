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
#include "pose/pose_model.h"
#include "pose/refine.h"
#include "posenet/stage1.h"
#include "posenet/stage2.h"

namespace dmask {

class PoseEstimator : public PoseModel {
 public:
  // The model folder holds stage 1 and stage 2; `options` says how they run.
  static absl::StatusOr<std::unique_ptr<PoseEstimator>> Load(const std::string& model_dir,
                                                             const PoseModelOptions& options);

  const GridSpec& grid() const { return grid_; }
  const std::string& model_dir() const override { return model_dir_; }

  // As PoseModel::Estimate.
  absl::StatusOr<std::vector<PoseAnswer>> Estimate(const std::vector<PoseQuery>& queries,
                                                   const CacheReader& cache,
                                                   const RetrieveFunction& retrieve) const override;

 private:
  PoseEstimator() = default;
  // The steps of Estimate(), in order: each query's CAD model (given, or
  // retrieved for its mask); the features and mask crops of the queries (and,
  // mirroring, of their mirrored crops); the two stages' answers; refinement
  // for the queries that ask for it.
  absl::Status ChooseModels(const std::vector<PoseQuery>& queries, const CacheReader& cache,
                            const RetrieveFunction& retrieve,
                            std::vector<PoseAnswer>* answers) const;
  // `mirrored` (non-null exactly when mirroring) gets stage 1's view of the
  // mirrored crops: their features and stage1_masks.
  absl::StatusOr<PoseSamples> Samples(const std::vector<PoseQuery>& queries,
                                      const std::vector<cv::Rect2d>& boxes,
                                      PoseSamples* mirrored) const;
  // The queries' masks (0/1 floats, one per query) cropped as their
  // features are: N×1×side×side uint8.
  absl::StatusOr<torch::Tensor> CropMasks(const std::vector<cv::Mat1f>& objects,
                                          const std::vector<cv::Rect2d>& boxes, int side) const;
  // `mirrored`: null, or Samples()' mirrored view, averaged into stage 1's answer.
  absl::Status Predict(const PoseSamples& samples, const PoseSamples* mirrored,
                       const CacheReader& cache, std::vector<PoseAnswer>* answers) const;
  absl::Status Refine(const std::vector<PoseQuery>& queries, const CacheReader& cache,
                      std::vector<PoseAnswer>* answers) const;

  std::string model_dir_;
  GridSpec grid_;
  double crop_margin_ = 0;  // model.json's "crop_margin", read by Load()
  std::vector<std::unique_ptr<FeatureExtractor>> encoders_;
  mutable Stage1Net stage1_{nullptr};
  mutable Stage2Net stage2_{nullptr};
  int candidates_ = 3;
  PoseModelOptions options_;  // Load()'s, checked
  RefineOptions refine_options_;
  mutable ModelMeshes meshes_{64};
};

}  // namespace dmask
