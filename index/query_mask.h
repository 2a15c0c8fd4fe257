#pragma once

// Query masks: an object mask of any size, normalized exactly as the
// geometry spec normalizes D-masks (tight crop to the set pixels, symmetric
// padding to a centred square, resampling to S×S by area: an output pixel is
// set when at least half of it is covered), so that it compares with D-masks.

#include <cstdint>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace dmask {

struct QueryMaskOptions {
  int mask_size = 128;              // S, as the cache's masks
  int64_t max_pixels = 64'000'000;  // larger images are refused
  uint64_t max_file_bytes = uint64_t{256} << 20;

  absl::Status Check() const;
};

// `image`: 8-bit, 1, 3 or 4 channels (colour is converted to grey); a pixel
// belongs to the object when its grey level is at least 128. Returns the
// packed S×S mask (renderer/mask.h layout). Fails when no pixel is set, or
// the image is too large or of another type.
absl::StatusOr<std::vector<uint8_t>> NormalizeMask(const cv::Mat& image,
                                                   const QueryMaskOptions& options);

// Which sides of the object's box the image border cuts (the box touches
// the border there: the object goes on beyond it), and the box's size.
struct MaskCut {
  bool left = false, right = false, top = false, bottom = false;
  int width = 0, height = 0;  // of the object's box, pixels

  bool any() const { return left || right || top || bottom; }
};

// Where a silhouette goes when it is compared with a query whose box the
// border cuts: the silhouette's box (edges x_low < x_high, y_top < y_bottom,
// y pointing down) with its cut sides moved in, at the query's proportions.
// Its uncut edges stay where they are, at the scale an uncut pair of edges
// gives (when both pairs are cut, the largest that fits); `shown_*` is the part
// of the box the query shows, and (left, top, side) the square the query's
// normalization pads that part to. The refinement (pose/refine.h) and the fine
// rerank (index/fine_rerank.h) both cut this way.
struct CutWindow {
  double shown_left = 0, shown_top = 0, shown_width = 0, shown_height = 0;
  double left = 0, top = 0, side = 0;
};
CutWindow WindowForCut(double x_low, double x_high, double y_top, double y_bottom,
                       const MaskCut& cut);

// The cut of a mask image (grey ≥ 128 is the object): a side is cut when the
// object's box lies within a pixel of the image border there. Fails as
// NormalizeMask() does.
absl::StatusOr<MaskCut> CutByBorder(const cv::Mat& image, const QueryMaskOptions& options);

// Decodes an encoded image (PNG, JPEG, BMP, TIFF, WebP or PNM; other files
// are refused by their first bytes) with cv::imdecode `flags`, within the
// size limits of `options` (a PNG's checked before decoding); 16-bit images
// come back 8-bit. `name` names it in errors.
absl::StatusOr<cv::Mat> DecodeImage(const std::string& encoded, const std::string& name,
                                    const QueryMaskOptions& options, int flags);

// Decodes an encoded image (PNG, JPEG, ...) after checking its size, and
// normalizes it. `name` names it in errors.
absl::StatusOr<std::vector<uint8_t>> DecodeAndNormalizeMask(const std::string& encoded,
                                                            const std::string& name,
                                                            const QueryMaskOptions& options);

// Reads and decodes a mask image file (any channels, 16-bit made 8-bit),
// within the size limits of `options`.
absl::StatusOr<cv::Mat> ReadMaskImage(const std::string& path, const QueryMaskOptions& options);

// Reads a mask image file and normalizes it.
absl::StatusOr<std::vector<uint8_t>> ReadAndNormalizeMask(const std::string& path,
                                                          const QueryMaskOptions& options);

}  // namespace dmask
