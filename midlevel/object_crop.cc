#include "midlevel/object_crop.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "codec/image_io.h"
#include "util/object_mask.h"
#include "util/status.h"

namespace dmask {

absl::Status ObjectCropOptions::Check() const {
  if (size < 8 || size > 2048) {
    return absl::InvalidArgumentError(absl::StrCat("crop size must be in 8..2048, got ", size));
  }
  if (!(margin >= 1.0 && margin <= 4.0)) {
    return absl::InvalidArgumentError(absl::StrCat("crop margin must be in [1, 4], got ", margin));
  }
  return absl::OkStatus();
}

cv::Rect2d CropSquare(const cv::Rect2d& box, const ObjectCropOptions& options) {
  const double side = options.margin * std::max(box.width, box.height);
  const double cx = box.x + 0.5 * box.width, cy = box.y + 0.5 * box.height;
  return {cx - 0.5 * side, cy - 0.5 * side, side, side};
}

namespace {

// The square around `box` resampled to S×S, for any pixel type.
absl::StatusOr<cv::Mat> WarpSquare(const cv::Mat& image, const cv::Rect2d& box,
                                   const ObjectCropOptions& options) {
  if (absl::Status status = options.Check(); !status.ok()) return status;
  if (image.empty()) return absl::InvalidArgumentError("the image is empty");
  if (!(box.width > 0 && box.height > 0) || !std::isfinite(box.x) || !std::isfinite(box.y) ||
      !std::isfinite(box.width) || !std::isfinite(box.height)) {
    return absl::InvalidArgumentError("the object box is empty or not finite");
  }
  const cv::Rect2d inside = box & cv::Rect2d(0, 0, image.cols, image.rows);
  if (inside.area() <= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("the object box [", box.x, ", ", box.y, ", ", box.x + box.width, ", ",
                     box.y + box.height, "] misses the ", image.cols, "×", image.rows, " image"));
  }
  // One affine warp: the square onto S×S. INTER_AREA is not available to
  // warps, so shrink-heavy crops go through a pre-blur of the right width.
  const cv::Rect2d square = CropSquare(box, options);
  const double scale = options.size / square.width;
  // The blur goes to a buffer of its own: `source` starts as a header of the
  // caller's pixels, which a blur into it would overwrite.
  cv::Mat source = image;
  if (scale < 0.5) {
    cv::Mat blurred;
    cv::GaussianBlur(image, blurred, cv::Size(0, 0), 0.5 / scale);
    source = blurred;
  }
  const cv::Matx23d warp(scale, 0, -square.x * scale + 0.5 * scale - 0.5, 0, scale,
                         -square.y * scale + 0.5 * scale - 0.5);
  cv::Mat warped;
  cv::warpAffine(source, warped, warp, cv::Size(options.size, options.size), cv::INTER_LINEAR,
                 cv::BORDER_REPLICATE);
  return warped;
}

}  // namespace

absl::StatusOr<cv::Mat3f> CropObject(const cv::Mat3b& image, const cv::Rect2d& box,
                                     const ObjectCropOptions& options) {
  DMASK_ASSIGN_OR_RETURN(const cv::Mat warped_any, WarpSquare(image, box, options));
  const cv::Mat3b warped = warped_any;
  cv::Mat3f crop(options.size, options.size);
  for (int r = 0; r < options.size; ++r) {
    for (int c = 0; c < options.size; ++c) {
      const cv::Vec3b& bgr = warped(r, c);
      crop(r, c) =
          cv::Vec3f(bgr[2] / 127.5f - 1.0f, bgr[1] / 127.5f - 1.0f, bgr[0] / 127.5f - 1.0f);
    }
  }
  return crop;
}

absl::StatusOr<cv::Mat> CropPlanes(const cv::Mat& image, const cv::Rect2d& box,
                                   const ObjectCropOptions& options) {
  if (image.depth() != CV_32F) {
    return absl::InvalidArgumentError("CropPlanes takes float images");
  }
  return WarpSquare(image, box, options);
}

absl::StatusOr<cv::Rect2d> SampleBox(const Pix3dDataset& dataset, const Pix3dSample& sample) {
  if (sample.bbox[2] > sample.bbox[0] && sample.bbox[3] > sample.bbox[1]) {
    return cv::Rect2d(sample.bbox[0], sample.bbox[1], sample.bbox[2] - sample.bbox[0],
                      sample.bbox[3] - sample.bbox[1]);
  }
  DMASK_ASSIGN_OR_RETURN(const cv::Mat mask,
                         ReadImage(dataset.PathOf(sample.mask), cv::IMREAD_GRAYSCALE));
  const cv::Rect box = cv::boundingRect(mask >= kObjectGreyLevel);
  if (box.area() == 0) {
    return absl::InvalidArgumentError(absl::StrCat(sample.mask, ": the object mask is empty"));
  }
  return cv::Rect2d(box);
}

absl::StatusOr<cv::Mat3f> CropSampleImage(const Pix3dDataset& dataset, const Pix3dSample& sample,
                                          const std::string& relative,
                                          const ObjectCropOptions& options) {
  DMASK_ASSIGN_OR_RETURN(const cv::Mat image,
                         ReadImage(dataset.PathOf(relative), cv::IMREAD_COLOR));
  DMASK_ASSIGN_OR_RETURN(const cv::Rect2d box, SampleBox(dataset, sample));
  absl::StatusOr<cv::Mat3f> crop = CropObject(image, box, options);
  if (!crop.ok())
    return absl::InvalidArgumentError(absl::StrCat(relative, ": ", crop.status().message()));
  return crop;
}

}  // namespace dmask
