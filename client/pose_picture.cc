#include "client/pose_picture.h"

#include <algorithm>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "codec/image_io.h"
#include "util/object_mask.h"

namespace dmask {
namespace {

constexpr int kPanel = 320;  // height of the image and D-mask panels

// An empty image when `bytes` do not decode (PosePicture names which).
cv::Mat Decode(const std::string& bytes, int flags) {
  return DecodeImageBytes(bytes, flags).value_or(cv::Mat());
}

}  // namespace

absl::StatusOr<cv::Mat3b> PosePicture(const std::string& image, const std::string& mask,
                                      const cv::Rect2d& box, const v1::PoseEstimate& estimate) {
  const cv::Mat3b photo = Decode(image, cv::IMREAD_COLOR);
  const cv::Mat1b object = Decode(mask, cv::IMREAD_GRAYSCALE);
  const cv::Mat1b dmask = Decode(estimate.dmask().data(), cv::IMREAD_GRAYSCALE);
  if (photo.empty()) return absl::InvalidArgumentError("picture: the image does not decode");
  if (object.size() != photo.size()) {
    return absl::InvalidArgumentError("picture: the mask is not the image's size");
  }
  if (dmask.empty()) return absl::InvalidArgumentError("picture: the reply's D-mask is not a PNG");

  // The image, the mask tinted green, the box in yellow.
  cv::Mat3b tinted = photo.clone();
  tinted.setTo(cv::Scalar(60, 200, 60), object >= kObjectGreyLevel);
  cv::addWeighted(photo, 0.55, tinted, 0.45, 0, tinted);
  const cv::Rect object_box =
      box.area() > 0 ? cv::Rect(box) : cv::boundingRect(object >= kObjectGreyLevel);
  const double scale = static_cast<double>(kPanel) / photo.rows;
  cv::Mat3b left;
  cv::resize(tinted, left, cv::Size(), scale, scale, cv::INTER_AREA);
  cv::rectangle(left,
                cv::Rect(cv::Point(object_box.tl() * scale), cv::Point(object_box.br() * scale)),
                cv::Scalar(0, 220, 255), 2);

  cv::Mat1b dmask_big;
  cv::resize(dmask, dmask_big, cv::Size(kPanel, kPanel), 0, 0, cv::INTER_NEAREST);
  cv::Mat3b right;
  cv::cvtColor(dmask_big, right, cv::COLOR_GRAY2BGR);

  std::vector<std::string> lines = {
      absl::StrFormat("azimuth %.0f deg (bin %d), elevation %.0f deg (bin %d)",
                      estimate.azimuth_deg(), estimate.bin().azimuth(), estimate.elevation_deg(),
                      estimate.bin().elevation()),
      absl::StrFormat("CAD %s (%s, %s)", estimate.cad_id(), estimate.category(),
                      estimate.cad_retrieved()
                          ? absl::StrFormat("retrieved, score %.3f", estimate.retrieval_score())
                          : "given")};
  if (estimate.has_refined()) {
    lines.push_back(
        absl::StrFormat("refined: azimuth %.1f, elevation %.1f, in-plane %.1f deg (IoU %.2f)",
                        estimate.refined().azimuth_deg(), estimate.refined().elevation_deg(),
                        estimate.refined().inplane_deg(), estimate.refined().iou()));
  }
  constexpr int kLine = 26, kHeader = 28;
  constexpr double kFontScale = 0.55;
  int width = left.cols + 8 + right.cols;
  for (const std::string& line : lines) {
    int baseline = 0;
    width = std::max(
        width,
        16 + cv::getTextSize(line, cv::FONT_HERSHEY_SIMPLEX, kFontScale, 1, &baseline).width);
  }
  cv::Mat3b picture(kHeader + kPanel + 8 + kLine * static_cast<int>(lines.size()), width,
                    cv::Vec3b(32, 32, 32));
  left.copyTo(picture(cv::Rect(0, kHeader, left.cols, left.rows)));
  right.copyTo(picture(cv::Rect(left.cols + 8, kHeader, right.cols, right.rows)));
  const cv::Scalar label(0, 200, 255), text(235, 235, 235);
  cv::putText(picture, "image, box, mask", cv::Point(8, 20), cv::FONT_HERSHEY_SIMPLEX, kFontScale,
              label, 1, cv::LINE_AA);
  cv::putText(picture, "chosen D-mask", cv::Point(left.cols + 16, 20), cv::FONT_HERSHEY_SIMPLEX,
              kFontScale, label, 1, cv::LINE_AA);
  for (size_t i = 0; i < lines.size(); ++i) {
    cv::putText(picture, lines[i], cv::Point(8, kHeader + kPanel + kLine * static_cast<int>(i + 1)),
                cv::FONT_HERSHEY_SIMPLEX, kFontScale, text, 1, cv::LINE_AA);
  }
  return picture;
}

}  // namespace dmask
