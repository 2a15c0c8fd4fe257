#pragma once

// The proxy tasks dmask's own mid-level encoders learn (Taskonomy's, as far as
// a synthetic dataset made by `dmask synth` supplies their targets), and the
// targets themselves: S×S crops with the input's square (object_crop.h),
// float, in [−1, 1], channels in RGB order.
//   normal        surface normals in camera coordinates (x, y, z), 3 channels
//   reshading     shading under one fixed light, 1 channel
//   depth         z-depth relative to the object's median, in target radii
//                 (the object's bounding sphere), clamped to ±1, 1 channel
//   edges         occlusion edges: depth jumps over 4 % of the depth, 1 channel
//   autoencoding  the input crop itself, 3 channels (the "generic features"
//                 stand-in for ImageNet features)

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "dataset/pix3d.h"
#include "midlevel/object_crop.h"

namespace dmask {

const std::vector<std::string>& ProxyTasks();

// Channels of a task's target; an unknown task is an error naming the known ones.
absl::StatusOr<int> ProxyTaskChannels(const std::string& task);

// The channels of a task's target that mirroring the crop left-right
// negates, besides flipping it: the normals' x (a surface facing right faces
// left in the mirror); none for the other tasks.
std::vector<int> MirrorNegatedChannels(const std::string& task);

// The target of `task` for one sample: CV_32FC(channels), options.size².
absl::StatusOr<cv::Mat> CropProxyTarget(const Pix3dDataset& dataset, const Pix3dSample& sample,
                                        const std::string& task, const ObjectCropOptions& options);

// The sample's visible mask with the same square: CV_32F in [0, 1].
absl::StatusOr<cv::Mat1f> CropSampleMask(const Pix3dDataset& dataset, const Pix3dSample& sample,
                                         const ObjectCropOptions& options);

}  // namespace dmask
