#include "midlevel/proxy_tasks.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "codec/image_io.h"
#include "util/object_mask.h"
#include "util/status.h"

namespace dmask {
namespace {

// Relative depth jump that makes an occlusion edge: 4 % of the nearer depth
// is far above the jumps of a surface at grazing angles one pixel apart at
// Pix3D's fields of view, and far below the gap between furniture and walls.
constexpr float kOcclusionJump = 0.04f;

absl::StatusOr<std::string> TargetPath(const Pix3dSample& sample, const std::string& field) {
  const auto it = sample.extra.find(field);
  if (it == sample.extra.end() || it->second.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat(sample.image, ": the annotation has no '", field,
                     "' target (proxy tasks need a synthetic dataset, made by dmask synth)"));
  }
  return it->second;
}

// The sample's depth in target radii (0 where nothing was hit).
absl::StatusOr<cv::Mat1f> ReadDepth(const Pix3dDataset& dataset, const Pix3dSample& sample) {
  DMASK_ASSIGN_OR_RETURN(const std::string path, TargetPath(sample, "depth"));
  DMASK_ASSIGN_OR_RETURN(const std::string scale_text, TargetPath(sample, "depth_scale"));
  double scale = 0;
  if (!absl::SimpleAtod(scale_text, &scale) || !(scale > 0)) {
    return absl::InvalidArgumentError(
        absl::StrCat(sample.image, ": depth_scale '", scale_text, "' is not a positive number"));
  }
  DMASK_ASSIGN_OR_RETURN(const cv::Mat raw, ReadImage(dataset.PathOf(path), cv::IMREAD_UNCHANGED));
  if (raw.type() != CV_16UC1) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": depth must be a 16-bit grey PNG"));
  }
  cv::Mat1f depth;
  raw.convertTo(depth, CV_32F, scale);
  return depth;
}

absl::StatusOr<cv::Mat1b> ReadMask(const Pix3dDataset& dataset, const Pix3dSample& sample) {
  DMASK_ASSIGN_OR_RETURN(const cv::Mat mask,
                         ReadImage(dataset.PathOf(sample.mask), cv::IMREAD_GRAYSCALE));
  return cv::Mat1b(mask >= kObjectGreyLevel);
}

// Depth minus its median over the object's visible pixels, clamped to ±1;
// pixels that hit nothing are far (+1).
absl::StatusOr<cv::Mat1f> RelativeDepth(const Pix3dDataset& dataset, const Pix3dSample& sample,
                                        const cv::Mat1f& depth) {
  DMASK_ASSIGN_OR_RETURN(const cv::Mat1b mask, ReadMask(dataset, sample));
  if (mask.size() != depth.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat(sample.mask, ": the mask and the depth image differ in size"));
  }
  std::vector<float> object;
  for (int r = 0; r < depth.rows; ++r) {
    for (int c = 0; c < depth.cols; ++c) {
      if (mask(r, c) && depth(r, c) > 0) object.push_back(depth(r, c));
    }
  }
  if (object.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat(sample.image, ": the object has no depth inside its mask"));
  }
  std::nth_element(object.begin(), object.begin() + static_cast<long>(object.size() / 2),
                   object.end());
  const float median = object[object.size() / 2];
  cv::Mat1f relative(depth.size());
  for (int r = 0; r < depth.rows; ++r) {
    for (int c = 0; c < depth.cols; ++c) {
      const float d = depth(r, c);
      relative(r, c) = d > 0 ? std::clamp(d - median, -1.0f, 1.0f) : 1.0f;
    }
  }
  return relative;
}

// 1 at a depth jump (or a hit next to a miss), 0 elsewhere, dilated to three
// pixels so that the edges survive the crop's resampling.
cv::Mat1f OcclusionEdges(const cv::Mat1f& depth) {
  cv::Mat1b edges(depth.size(), uint8_t{0});
  const auto jump = [](float a, float b) {
    if ((a > 0) != (b > 0)) return true;
    return a > 0 && std::abs(a - b) > kOcclusionJump * std::min(a, b);
  };
  for (int r = 0; r < depth.rows; ++r) {
    for (int c = 0; c < depth.cols; ++c) {
      if ((c + 1 < depth.cols && jump(depth(r, c), depth(r, c + 1))) ||
          (r + 1 < depth.rows && jump(depth(r, c), depth(r + 1, c)))) {
        edges(r, c) = 255;
      }
    }
  }
  cv::dilate(edges, edges, cv::getStructuringElement(cv::MORPH_RECT, {3, 3}));
  cv::Mat1f result;
  edges.convertTo(result, CV_32F, 1.0 / 255.0);
  return result;
}

absl::StatusOr<cv::Mat> CropWithBox(const Pix3dDataset& dataset, const Pix3dSample& sample,
                                    const std::string& what, const cv::Mat& image,
                                    const ObjectCropOptions& options) {
  DMASK_ASSIGN_OR_RETURN(const cv::Rect2d box, SampleBox(dataset, sample));
  absl::StatusOr<cv::Mat> crop = CropPlanes(image, box, options);
  if (!crop.ok())
    return absl::InvalidArgumentError(absl::StrCat(what, ": ", crop.status().message()));
  return crop;
}

}  // namespace

const std::vector<std::string>& ProxyTasks() {
  static const std::vector<std::string>* const kTasks =
      new std::vector<std::string>{"normal", "reshading", "depth", "edges", "autoencoding"};
  return *kTasks;
}

absl::StatusOr<int> ProxyTaskChannels(const std::string& task) {
  if (task == "normal" || task == "autoencoding") return 3;
  if (task == "reshading" || task == "depth" || task == "edges") return 1;
  return absl::InvalidArgumentError(
      absl::StrCat("task: unknown '", task, "'; dmask trains ", absl::StrJoin(ProxyTasks(), ", ")));
}

std::vector<int> MirrorNegatedChannels(const std::string& task) {
  if (task == "normal") return {0};
  return {};
}

absl::StatusOr<cv::Mat> CropProxyTarget(const Pix3dDataset& dataset, const Pix3dSample& sample,
                                        const std::string& task, const ObjectCropOptions& options) {
  DMASK_RETURN_IF_ERROR(ProxyTaskChannels(task).status());
  if (task == "autoencoding") return CropSampleImage(dataset, sample, sample.image, options);
  if (task == "normal" || task == "reshading") {
    DMASK_ASSIGN_OR_RETURN(const std::string path, TargetPath(sample, task));
    DMASK_ASSIGN_OR_RETURN(const cv::Mat3f crop, CropSampleImage(dataset, sample, path, options));
    if (task == "normal") return cv::Mat(crop);
    cv::Mat1f grey;
    cv::extractChannel(crop, grey, 0);
    return cv::Mat(grey);
  }
  DMASK_ASSIGN_OR_RETURN(const cv::Mat1f depth, ReadDepth(dataset, sample));
  const std::string& path = sample.extra.at("depth");
  if (task == "depth") {
    DMASK_ASSIGN_OR_RETURN(const cv::Mat1f relative, RelativeDepth(dataset, sample, depth));
    return CropWithBox(dataset, sample, path, relative, options);
  }
  DMASK_ASSIGN_OR_RETURN(const cv::Mat edges,
                         CropWithBox(dataset, sample, path, OcclusionEdges(depth), options));
  return cv::Mat(edges * 2.0 - 1.0);
}

absl::StatusOr<cv::Mat1f> CropSampleMask(const Pix3dDataset& dataset, const Pix3dSample& sample,
                                         const ObjectCropOptions& options) {
  DMASK_ASSIGN_OR_RETURN(const cv::Mat1b mask, ReadMask(dataset, sample));
  cv::Mat1f plane;
  mask.convertTo(plane, CV_32F, 1.0 / 255.0);
  DMASK_ASSIGN_OR_RETURN(const cv::Mat crop,
                         CropWithBox(dataset, sample, sample.mask, plane, options));
  return cv::Mat1f(crop);
}

}  // namespace dmask
