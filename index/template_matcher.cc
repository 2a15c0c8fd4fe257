#include "index/template_matcher.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "renderer/mask.h"

namespace dmask {
namespace {

cv::Mat1f ToFloat(const uint8_t* packed, int size) {
  cv::Mat1f image;
  UnpackMask(packed, size).convertTo(image, CV_32F, 1.0 / 255);
  return image;
}

cv::Mat1f Shrink(const cv::Mat1f& image, double scale) {
  const int side = std::max(1, static_cast<int>(std::lround(image.cols * scale)));
  cv::Mat1f shrunk;
  cv::resize(image, shrunk, cv::Size(side, side), 0, 0, cv::INTER_AREA);
  return shrunk;
}

float BestMatch(const cv::Mat1f& image, const cv::Mat1f& templ) {
  cv::Mat1f result;
  cv::matchTemplate(image, templ, result, cv::TM_CCORR_NORMED);
  double best = 0;
  cv::minMaxLoc(result, nullptr, &best);
  // An empty image region gives NaN (0/0): no match there.
  return std::isfinite(best) ? static_cast<float>(best) : 0.0f;
}

}  // namespace

absl::Status TemplateMatchOptions::Check() const {
  if (mask_size < 8 || mask_size > 1024) {
    return absl::InvalidArgumentError(
        absl::StrCat("mask size must be in 8..1024, got ", mask_size));
  }
  if (scales.empty()) return absl::InvalidArgumentError("template matching needs a scale");
  for (const double scale : scales) {
    if (!(scale >= 0.25 && scale <= 4.0)) {
      return absl::InvalidArgumentError(
          absl::StrCat("template matching scales must be in 0.25..4, got ", scale));
    }
  }
  return absl::OkStatus();
}

TemplateMatcher::TemplateMatcher(const TemplateMatchOptions& options) : options_(options) {}

TemplateMatcher::Query TemplateMatcher::Prepare(const uint8_t* packed_query) const {
  Query query;
  query.full = ToFloat(packed_query, options_.mask_size);
  for (const double scale : options_.scales) {
    if (scale < 1.0) query.shrunk.push_back(Shrink(query.full, scale));
  }
  return query;
}

float TemplateMatcher::Score(const Query& query, const uint8_t* packed_gallery) const {
  const cv::Mat1f gallery = ToFloat(packed_gallery, options_.mask_size);
  float best = 0.0f;
  size_t shrunk = 0;
  for (const double scale : options_.scales) {
    if (scale < 1.0) {
      best = std::max(best, BestMatch(gallery, query.shrunk[shrunk++]));
    } else if (scale > 1.0) {
      best = std::max(best, BestMatch(query.full, Shrink(gallery, 1.0 / scale)));
    } else {
      best = std::max(best, BestMatch(gallery, query.full));
    }
  }
  return best;
}

}  // namespace dmask
