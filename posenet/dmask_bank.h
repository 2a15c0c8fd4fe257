#pragma once

// The D-masks stage 2 compares with, in the frame of the feature crop. A
// D-mask is the silhouette's box padded to a square (geometry spec); the
// feature crop is the object's box padded to a square and widened by the crop
// margin. So a D-mask, shrunk by 1/margin and centred in an R×R frame, lies
// where the object lies in its crop.
//
// A bank holds the placed D-masks of a set of CAD models from one cache.
// Immutable once made; thread safe.

#include <cstdint>
#include <string>
#include <unordered_map>
#include <vector>

#include "absl/status/statusor.h"
#include "cache/cache.h"
#include "renderer/camera.h"
#include "torch/types.h"

namespace dmask {

// A 0/255 S×S D-mask placed in an R×R crop frame: R×R float in [0, 1]
// (area resampling, so borders are fractional).
cv::Mat1f PlaceDMaskInCrop(const cv::Mat1b& dmask, int side, double margin);

class DMaskBank {
 public:
  DMaskBank() = default;

  // The D-masks of `model_ids` (duplicates allowed) from `cache`, placed at
  // side R for a crop `margin`. A model missing from the cache, or a damaged
  // mask, is an error naming it and the cache.
  static absl::StatusOr<DMaskBank> Create(const CacheReader& cache,
                                          const std::vector<std::string>& model_ids, int side,
                                          double margin, int threads);

  const GridSpec& grid() const { return grid_; }
  int side() const { return side_; }
  int64_t model_count() const { return masks_.defined() ? masks_.size(0) : 0; }

  // The bank's row of a model; NOT_FOUND naming it.
  absl::StatusOr<int64_t> Row(const std::string& model_id) const;
  // Rows of many models, in order (a long tensor).
  absl::StatusOr<torch::Tensor> Rows(const std::vector<std::string>& model_ids) const;

  // n×1×R×R float in [0, 1]: the D-mask of model rows[i] at
  // (azimuth_bins[i], elevation_bins[i]); all three are n long tensors.
  torch::Tensor Gather(const torch::Tensor& rows, const torch::Tensor& azimuth_bins,
                       const torch::Tensor& elevation_bins) const;

 private:
  GridSpec grid_;
  int side_ = 0;
  std::string cache_path_;
  torch::Tensor masks_;  // models × views × R × R uint8 (0–255)
  std::unordered_map<std::string, int64_t> rows_;
};

}  // namespace dmask
