#include "posenet/dmask_bank.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "renderer/mask.h"
#include "util/check.h"
#include "util/parallel.h"
#include "util/status.h"

namespace dmask {

cv::Mat1f PlaceDMaskInCrop(const cv::Mat1b& dmask, int side, double margin) {
  DMASK_CHECK(side > 0 && margin >= 1 && !dmask.empty());
  const int inner = std::clamp(static_cast<int>(std::lround(side / margin)), 1, side);
  cv::Mat1f unit;
  dmask.convertTo(unit, CV_32F, 1.0 / 255.0);
  cv::Mat1f shrunk;
  cv::resize(unit, shrunk, cv::Size(inner, inner), 0, 0, cv::INTER_AREA);
  cv::Mat1f placed(side, side, 0.0f);
  const int offset = (side - inner) / 2;
  shrunk.copyTo(placed(cv::Rect(offset, offset, inner, inner)));
  return placed;
}

absl::StatusOr<DMaskBank> DMaskBank::Create(const CacheReader& cache,
                                            const std::vector<std::string>& model_ids, int side,
                                            double margin, int threads) {
  if (side < 4 || side > 1024 || !(margin >= 1 && margin <= 4)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "D-mask bank: side must be in 4..1024 and margin in [1, 4], got ", side, " and ", margin));
  }
  DMaskBank bank;
  bank.grid_ = cache.options().grid;
  bank.side_ = side;
  bank.cache_path_ = cache.path();
  std::vector<int64_t> cache_rows;
  for (const std::string& id : model_ids) {
    if (bank.rows_.count(id)) continue;
    const std::optional<int64_t> found = cache.Find(id);
    if (!found) {
      return absl::NotFoundError(absl::StrCat("CAD model '", id, "' is not in cache '",
                                              cache.path(), "' (dmask precompute it)"));
    }
    bank.rows_[id] = static_cast<int64_t>(cache_rows.size());
    cache_rows.push_back(*found);
  }
  const int views = bank.grid_.views();
  const int size = cache.options().mask_size;
  bank.masks_ =
      torch::zeros({static_cast<int64_t>(cache_rows.size()), views, side, side}, torch::kUInt8);
  std::vector<absl::Status> errors(cache_rows.size());
  ParallelFor(static_cast<int64_t>(cache_rows.size()), threads, [&](int64_t row, int) {
    absl::StatusOr<const uint8_t*> grid = cache.Grid(cache_rows[static_cast<size_t>(row)]);
    if (!grid.ok()) {
      errors[static_cast<size_t>(row)] = grid.status();
      return;
    }
    for (int view = 0; view < views; ++view) {
      const cv::Mat1b dmask = UnpackMask(*grid + view * cache.options().mask_bytes(), size);
      cv::Mat1b bytes;
      PlaceDMaskInCrop(dmask, side, margin).convertTo(bytes, CV_8U, 255.0);
      std::memcpy(bank.masks_[row][view].data_ptr<uint8_t>(), bytes.data,
                  static_cast<size_t>(side) * static_cast<size_t>(side));
    }
  });
  for (const absl::Status& error : errors) DMASK_RETURN_IF_ERROR(error);
  return bank;
}

absl::StatusOr<int64_t> DMaskBank::Row(const std::string& model_id) const {
  const auto it = rows_.find(model_id);
  if (it == rows_.end()) {
    return absl::NotFoundError(
        absl::StrCat("CAD model '", model_id, "' has no D-masks here (cache '", cache_path_, "')"));
  }
  return it->second;
}

absl::StatusOr<torch::Tensor> DMaskBank::Rows(const std::vector<std::string>& model_ids) const {
  std::vector<int64_t> rows;
  rows.reserve(model_ids.size());
  for (const std::string& id : model_ids) {
    DMASK_ASSIGN_OR_RETURN(const int64_t row, Row(id));
    rows.push_back(row);
  }
  return torch::tensor(rows, torch::kLong);
}

torch::Tensor DMaskBank::Gather(const torch::Tensor& rows, const torch::Tensor& azimuth_bins,
                                const torch::Tensor& elevation_bins) const {
  // ViewIndex is azimuth-major: view = azimuth · elevation_bins + elevation.
  const torch::Tensor views = azimuth_bins * grid_.elevation_bins + elevation_bins;
  const torch::Tensor flat = masks_.view({-1, side_, side_});
  const torch::Tensor index = rows * grid_.views() + views;
  return flat.index_select(0, index).unsqueeze(1).to(torch::kFloat) / 255.0;
}

}  // namespace dmask
