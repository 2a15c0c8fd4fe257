#pragma once

// The one preprocessing every mid-level encoder sees, as the paper uses it:
// a square crop around the object's box (its larger side times a context
// margin, centred on the box, the image's border replicated where the square
// leaves the image), resized to S×S by area, as RGB in [−1, 1] — the
// Taskonomy encoders' input.

#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "dataset/pix3d.h"

namespace dmask {

struct ObjectCropOptions {
  int size = 256;        // S: the encoders' input side
  double margin = 1.15;  // the square's side over the box's larger side; >= 1

  absl::Status Check() const;
};

// `image` is 8-bit BGR (as OpenCV reads it); `box` the object's box in its
// pixels, [x0, x1) × [y0, y1). Returns S×S CV_32FC3, channels R, G, B in
// [−1, 1]. An empty box, or one that misses the image, is an error.
absl::StatusOr<cv::Mat3f> CropObject(const cv::Mat3b& image, const cv::Rect2d& box,
                                     const ObjectCropOptions& options);

// The same square and resampling for a float image of any channel count
// (proxy-task targets, masks), values kept as they are.
absl::StatusOr<cv::Mat> CropPlanes(const cv::Mat& image, const cv::Rect2d& box,
                                   const ObjectCropOptions& options);

// The square (in image pixels) that CropObject() resamples.
cv::Rect2d CropSquare(const cv::Rect2d& box, const ObjectCropOptions& options);

// The object's box in a dataset sample: its annotation's bbox, else the box
// of its mask.
absl::StatusOr<cv::Rect2d> SampleBox(const Pix3dDataset& dataset, const Pix3dSample& sample);

// Reads `relative` (the sample's image, or one of its targets: normals,
// re-shading) under the dataset root and crops it around the sample's box.
absl::StatusOr<cv::Mat3f> CropSampleImage(const Pix3dDataset& dataset, const Pix3dSample& sample,
                                          const std::string& relative,
                                          const ObjectCropOptions& options);

}  // namespace dmask
