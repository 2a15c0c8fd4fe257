#include "index/fine_rerank.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <opencv2/imgproc.hpp>
#include <utility>

#include "absl/strings/str_cat.h"
#include "dataset/view_prior.h"
#include "renderer/mask.h"
#include "util/status.h"

namespace dmask {
namespace {

// A D-mask (S×S, normalized) cut as the query's box is cut (WindowForCut,
// in the D-mask's pixels), then normalized as the query was, into `out`
// (PackedMaskBytes(S)): what lies beyond the cut edges is dropped;
// nearest-neighbour sampling. Bit by bit on the packed
// mask: it runs for every view scored again.
void CutDMask(const uint8_t* packed, int size, const MaskCut& cut, std::vector<int>* columns,
              uint8_t* out) {
  std::memset(out, 0, PackedMaskBytes(size));
  // The D-mask's box.
  int x_min = size, x_max = -1, y_min = size, y_max = -1;
  for (int row = 0; row < size; ++row) {
    for (int column = 0; column < size; ++column) {
      if (!MaskBit(packed, size, row, column)) continue;
      x_min = std::min(x_min, column);
      x_max = std::max(x_max, column);
      y_min = std::min(y_min, row);
      y_max = row;
    }
  }
  if (x_max < 0) return;
  const CutWindow window = WindowForCut(x_min, x_max + 1, y_min, y_max + 1, cut);
  const double x_low = window.shown_left, shown_width = window.shown_width;
  const double y_low = window.shown_top, shown_height = window.shown_height;
  const double left = window.left, top = window.top, side = window.side;
  // Each output column's source column, −1 outside the shown box.
  columns->assign(static_cast<size_t>(size), -1);
  for (int column = 0; column < size; ++column) {
    const double x = left + (column + 0.5) * side / size;
    if (x >= x_low && x < x_low + shown_width && x >= 0 && x < size) {
      (*columns)[static_cast<size_t>(column)] = static_cast<int>(x);
    }
  }
  for (int row = 0; row < size; ++row) {
    const double y = top + (row + 0.5) * side / size;
    if (y < y_low || y >= y_low + shown_height || y < 0 || y >= size) continue;
    const int source_row = static_cast<int>(y);
    for (int column = 0; column < size; ++column) {
      const int source = (*columns)[static_cast<size_t>(column)];
      if (source < 0 || !MaskBit(packed, size, source_row, source)) continue;
      const size_t bit =
          static_cast<size_t>(row) * static_cast<size_t>(size) + static_cast<size_t>(column);
      out[bit >> 3] |= static_cast<uint8_t>(0x80u >> (bit & 7));
    }
  }
}

// The normalized query (S×S) normalized again at `size`, turned in the image
// plane by `degrees` (counter-clockwise) about its centre first.
absl::StatusOr<std::vector<uint8_t>> QueryAt(const uint8_t* packed, int mask_size, int size,
                                             double degrees) {
  cv::Mat1b grey = UnpackMask(packed, mask_size) * 255;
  if (degrees != 0) {
    // On a canvas large enough for any turn of the square.
    const int margin = mask_size / 4;  // a square turned by 45° needs 0.21 of its side
    cv::Mat1b canvas(mask_size + 2 * margin, mask_size + 2 * margin, uint8_t{0});
    grey.copyTo(canvas(cv::Rect(margin, margin, mask_size, mask_size)));
    const cv::Point2f centre(0.5f * static_cast<float>(canvas.cols),
                             0.5f * static_cast<float>(canvas.rows));
    cv::warpAffine(canvas, grey, cv::getRotationMatrix2D(centre, degrees, 1.0), canvas.size(),
                   cv::INTER_LINEAR);
  }
  QueryMaskOptions options;
  options.mask_size = size;
  return NormalizeMask(grey, options);
}

}  // namespace

absl::Status FineRerankOptions::Check() const {
  if (candidates < 1 || candidates > 100) {
    return absl::InvalidArgumentError(
        absl::StrCat("fine rerank candidates must be in 1..100, got ", candidates));
  }
  if (refit_views < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("fine rerank refit_views must be >= 1, got ", refit_views));
  }
  if (!(turn_step > 0) || turn_steps < 0 || !(turn_step * turn_steps <= 45)) {
    return absl::InvalidArgumentError(
        absl::StrCat("fine rerank turns need turn_step > 0, turn_steps >= 0 and at most 45 "
                     "degrees in all, got ",
                     turn_steps, " x ", turn_step));
  }
  if (!(prior_weight >= 0) || !std::isfinite(prior_weight)) {
    return absl::InvalidArgumentError("fine rerank prior_weight must be finite and >= 0");
  }
  return absl::OkStatus();
}

FineReranker::FineReranker(std::vector<std::unique_ptr<CacheReader>> fine,
                           const FineRerankOptions& options)
    : fine_(std::move(fine)), options_(options) {}

absl::StatusOr<std::unique_ptr<FineReranker>> FineReranker::Create(
    const Gallery& gallery, const std::vector<std::string>& paths,
    const FineRerankOptions& options) {
  DMASK_RETURN_IF_ERROR(options.Check());
  if (paths.empty()) return absl::InvalidArgumentError("the fine rerank needs a cache");
  std::vector<std::unique_ptr<CacheReader>> fine;
  for (const std::string& path : paths) {
    DMASK_ASSIGN_OR_RETURN(std::unique_ptr<CacheReader> cache, CacheReader::Open(path));
    fine.push_back(std::move(cache));
  }
  const DMaskOptions& first = fine.front()->options();
  for (const std::unique_ptr<CacheReader>& cache : fine) {
    const DMaskOptions& these = cache->options();
    if (these.grid.azimuth_bins != first.grid.azimuth_bins ||
        these.grid.elevation_bins != first.grid.elevation_bins ||
        these.mask_size != first.mask_size) {
      return absl::InvalidArgumentError(absl::StrCat(
          "fine cache '", cache->path(), "' has ", these.grid.azimuth_bins, " x ",
          these.grid.elevation_bins, " views at ", these.mask_size, " px, but '",
          fine.front()->path(), "' has ", first.grid.azimuth_bins, " x ", first.grid.elevation_bins,
          " at ", first.mask_size, ": fine caches share one grid"));
    }
    for (const GalleryModel& model : gallery.models) {
      if (!cache->Find(model.id)) {
        return absl::FailedPreconditionError(
            absl::StrCat("fine cache '", cache->path(), "' lacks model '", model.id,
                         "' of the index; precompute it from the same libraries"));
      }
    }
    // Every mask checked once here (which also brings the file into memory),
    // so that queries read whole grids without checking them again.
    DMASK_RETURN_IF_ERROR(cache->Verify());
  }
  return std::unique_ptr<FineReranker>(new FineReranker(std::move(fine), options));
}

absl::StatusOr<FineRerankResult> FineReranker::Rerank(const RetrievalRequest& request,
                                                      const MaskCut& cut,
                                                      const RetrievalResult& indexed) const {
  if (request.packed_query == nullptr) return absl::InvalidArgumentError("no query mask");
  if (request.top_k < 1) {
    return absl::InvalidArgumentError(absl::StrCat("top must be positive, got ", request.top_k));
  }
  const DMaskOptions& grid_options = fine_.front()->options();
  const GridSpec& grid = grid_options.grid;
  const int size = grid_options.mask_size;
  const size_t bytes = static_cast<size_t>(grid_options.mask_bytes());
  const bool is_cut = cut.any() && cut.width > 0 && cut.height > 0;

  // The query at the fine size, and turned (an uncut query only: a cut
  // query's box is the border's, which a turn would not keep).
  std::vector<std::vector<uint8_t>> queries;
  DMASK_ASSIGN_OR_RETURN(std::vector<uint8_t> query,
                         QueryAt(request.packed_query, request.mask_size, size, 0));
  queries.push_back(std::move(query));
  if (!is_cut) {
    for (int step = 1; step <= options_.turn_steps; ++step) {
      for (const double sign : {-1.0, 1.0}) {
        DMASK_ASSIGN_OR_RETURN(std::vector<uint8_t> turned,
                               QueryAt(request.packed_query, request.mask_size, size,
                                       sign * step * options_.turn_step));
        queries.push_back(std::move(turned));
      }
    }
  }

  FineRerankResult result;
  result.indexed = indexed;
  result.models = indexed.per_model;
  const size_t reranked = std::min(result.models.size(), static_cast<size_t>(options_.candidates));
  std::vector<std::pair<FineView, RetrievalHit>> scored;
  std::vector<std::pair<double, int>> by_iou(static_cast<size_t>(grid.views()));
  std::vector<uint8_t> cut_view(bytes);  // scratch of CutDMask
  std::vector<int> columns;
  for (size_t c = 0; c < reranked; ++c) {
    const RetrievalHit& hit = result.models[c];
    std::vector<const uint8_t*> grids;  // each fine cache's views of the model
    for (const std::unique_ptr<CacheReader>& cache : fine_) {
      const std::optional<int64_t> model = cache->Find(hit.model_id);
      if (!model) {
        return absl::FailedPreconditionError(
            absl::StrCat("fine cache '", cache->path(), "' lacks model '", hit.model_id, "'"));
      }
      grids.push_back(cache->UncheckedGrid(*model));  // verified at Create()
    }
    // 1. Every view of the first cache, the query as it is.
    for (int v = 0; v < grid.views(); ++v) {
      by_iou[static_cast<size_t>(v)] = {
          PackedMaskIou(queries.front().data(), grids.front() + bytes * static_cast<size_t>(v),
                        bytes),
          v};
    }
    const size_t refit = std::min(by_iou.size(), static_cast<size_t>(options_.refit_views));
    std::partial_sort(by_iou.begin(), by_iou.begin() + static_cast<std::ptrdiff_t>(refit),
                      by_iou.end(), [](const auto& a, const auto& b) {
                        return a.first != b.first ? a.first > b.first : a.second < b.second;
                      });
    // 2. The best views again, at every distance, cut or turned.
    FineView best;
    best.fit = -1e300;
    for (size_t k = 0; k < refit; ++k) {
      const int v = by_iou[k].second;
      const double azimuth = grid.AzimuthCenter(v / grid.elevation_bins);
      const double elevation = grid.ElevationCenter(v % grid.elevation_bins);
      const double log_ratio =
          request.view_prior ? request.view_prior->LogRatio(hit.category, azimuth, elevation) : 0;
      for (size_t f = 0; f < grids.size(); ++f) {
        const uint8_t* view = grids[f] + bytes * static_cast<size_t>(v);
        double iou = 0;
        if (is_cut) {
          CutDMask(view, size, cut, &columns, cut_view.data());
          iou = PackedMaskIou(queries.front().data(), cut_view.data(), bytes);
        } else {
          for (const std::vector<uint8_t>& q : queries) {
            iou = std::max(iou, PackedMaskIou(q.data(), view, bytes));
          }
        }
        const double fit = iou + options_.prior_weight * log_ratio;
        if (fit > best.fit) {
          best = {azimuth, elevation, fine_[f]->options().distance, iou, fit};
        }
      }
    }
    scored.emplace_back(best, hit);
  }
  // Best fit first; ties keep the index's order.
  std::stable_sort(scored.begin(), scored.end(),
                   [](const auto& a, const auto& b) { return a.first.fit > b.first.fit; });
  for (size_t c = 0; c < reranked; ++c) {
    result.views.push_back(scored[c].first);
    result.models[c] = scored[c].second;
  }
  const size_t top_k = static_cast<size_t>(request.top_k);
  for (std::vector<RetrievalHit>* hits :
       {&result.indexed.hits, &result.indexed.per_model, &result.models}) {
    if (hits->size() > top_k) hits->resize(top_k);
  }
  if (result.views.size() > top_k) result.views.resize(top_k);
  return result;
}

int FineReranker::IndexTopK(int top_k) const { return std::max(top_k, options_.candidates); }

absl::StatusOr<FineRerankResult> FineReranker::Retrieve(const RetrievalRequest& request,
                                                        const MaskCut& cut,
                                                        const RetrieveFunction& retrieve) const {
  RetrievalRequest asked = request;
  asked.top_k = IndexTopK(request.top_k);
  DMASK_ASSIGN_OR_RETURN(const RetrievalResult indexed, retrieve(asked));
  return Rerank(request, cut, indexed);
}

}  // namespace dmask
