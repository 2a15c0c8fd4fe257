#include "dataset/mask_degradation.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"

namespace dmask {
namespace {

// Removes the fraction `fraction` of the object beyond a line of direction
// `angle` (an occluder's edge, or the image border when axis-aligned).
void CutAway(cv::Mat1b* mask, double fraction, double angle) {
  std::vector<cv::Point> points;
  cv::findNonZero(*mask, points);
  if (points.empty() || fraction <= 0) return;
  const double dx = std::cos(angle), dy = std::sin(angle);
  std::vector<double> along;
  along.reserve(points.size());
  for (const cv::Point& p : points) along.push_back(p.x * dx + p.y * dy);
  std::vector<double> sorted = along;
  const size_t cut = static_cast<size_t>((1.0 - fraction) * static_cast<double>(sorted.size()));
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(cut), sorted.end());
  const double threshold = sorted[cut];
  for (size_t i = 0; i < points.size(); ++i) {
    if (along[i] >= threshold) (*mask)(points[i]) = 0;
  }
}

cv::Mat Disc(int radius) {
  return cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * radius + 1, 2 * radius + 1));
}

}  // namespace

const std::vector<MaskDegradation>& RetrievalQueryLevels() {
  static const auto* const kLevels = new std::vector<MaskDegradation>{
      {"clean", 0, 0, 0, 0, 0},
      {"light", 1, 1, 0, 0, 0},
      {"medium", 2, 2, 0.10, 0.20, 0},
      {"heavy", 3, 3, 0.20, 0.30, 0.5},
  };
  return *kLevels;
}

const std::vector<MaskDegradation>& PredictedMaskLevels() {
  // Occlusion and truncation are real in a synthetic scene, so the predicted
  // masks add only what a detector gets wrong.
  static const auto* const kLevels = new std::vector<MaskDegradation>{
      {"light", 1, 1, 0, 0, 0, 0, 0.03, 0, true},
      {"medium", 2, 2, 0, 0, 0, 1, 0.03, 1, true},
      {"heavy", 3, 3, 0, 0, 0, 2, 0.04, 2, true},
  };
  return *kLevels;
}

absl::StatusOr<MaskDegradation> PredictedMaskLevel(const std::string& name) {
  std::string names;
  for (const MaskDegradation& level : PredictedMaskLevels()) {
    if (level.name == name) return level;
    absl::StrAppend(&names, names.empty() ? "" : ", ", level.name);
  }
  return absl::InvalidArgumentError(
      absl::StrCat("predicted-mask level: unknown '", name, "'; the levels are ", names));
}

cv::Mat1b DegradeMask(const cv::Mat1b& silhouette, const MaskDegradation& level,
                      std::mt19937* random) {
  cv::Mat1b mask = silhouette.clone();
  std::uniform_real_distribution<double> unit(0, 1);
  double scale = 1.0;
  if (level.relative_to_box) {
    const cv::Rect box = cv::boundingRect(mask);
    scale = std::clamp(std::max(box.width, box.height) / 128.0, 0.25, 4.0);
  }
  auto pixels = [scale](int amount) {
    return amount > 0 ? std::max(1, static_cast<int>(std::lround(amount * scale))) : 0;
  };
  if (level.noise_px > 0) {
    // A smooth random field added to a blurred mask, thresholded: a ragged
    // boundary that moves by about noise_px.
    cv::RNG field_random((*random)());
    cv::Mat1f noise(mask.size());
    field_random.fill(noise, cv::RNG::NORMAL, 0, 1);
    cv::GaussianBlur(noise, noise, cv::Size(0, 0), 2.0);
    cv::normalize(noise, noise, -1, 1, cv::NORM_MINMAX);
    cv::Mat1f soft;
    mask.convertTo(soft, CV_32F, 1.0 / 255);
    cv::GaussianBlur(soft, soft, cv::Size(0, 0), level.noise_px * scale);
    soft += 0.35f * noise;
    mask = soft > 0.5f;
  }
  if (level.morph_px > 0) {
    const int radius = 1 + static_cast<int>(unit(*random) * pixels(level.morph_px));
    if (unit(*random) < 0.5) {
      cv::erode(mask, mask, Disc(radius));
    } else {
      cv::dilate(mask, mask, Disc(radius));
    }
  }
  if (level.occlusion_high > 0) {
    const double fraction =
        level.occlusion_low + unit(*random) * (level.occlusion_high - level.occlusion_low);
    CutAway(&mask, fraction, unit(*random) * 2 * M_PI);
  }
  if (unit(*random) < level.truncation_prob) {
    const int side = static_cast<int>(unit(*random) * 4);
    CutAway(&mask, 0.10 + 0.10 * unit(*random), side * M_PI / 2);
  }
  if (level.thin_part_px > 0) {
    cv::Mat1b opened;
    cv::morphologyEx(mask, opened, cv::MORPH_OPEN, Disc(pixels(level.thin_part_px)));
    if (cv::countNonZero(opened) > cv::countNonZero(mask) / 2) mask = opened;
  }
  if (level.max_holes > 0) {
    const cv::Rect box = cv::boundingRect(mask);
    const int holes = static_cast<int>(unit(*random) * (level.max_holes + 1));
    const double radius = level.hole_radius * std::max(box.width, box.height);
    for (int i = 0; i < holes && box.area() > 0; ++i) {
      // Holes only where the mask is thick enough to keep its outline.
      const cv::Point centre(box.x + static_cast<int>(unit(*random) * box.width),
                             box.y + static_cast<int>(unit(*random) * box.height));
      const int r = std::max(1, static_cast<int>(radius * (0.5 + unit(*random))));
      cv::Mat1b inner;
      cv::erode(mask, inner, Disc(r));
      if (inner(centre) == 0) continue;
      cv::circle(mask, centre, r, cv::Scalar(0), cv::FILLED);
    }
  }
  return mask;
}

}  // namespace dmask
