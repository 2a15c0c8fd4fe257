#include "dataset/stats.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace dmask {
namespace {

void Count(double value, double low, double step, std::vector<int64_t>* histogram) {
  const int last = static_cast<int>(histogram->size()) - 1;
  const int bin = static_cast<int>(std::floor((value - low) / step));
  ++(*histogram)[std::clamp(bin, 0, last)];
}

std::string Bar(int64_t count, int64_t largest, int width) {
  const int length =
      largest > 0 ? static_cast<int>(std::lround(static_cast<double>(count) * width / largest)) : 0;
  return std::string(static_cast<size_t>(length), '#');
}

void AppendHistogram(const std::string& title, const std::vector<int64_t>& histogram, double low,
                     double step, std::string* out) {
  absl::StrAppend(out, title, "\n");
  const int64_t largest = *std::max_element(histogram.begin(), histogram.end());
  for (size_t i = 0; i < histogram.size(); ++i) {
    absl::StrAppend(
        out, absl::StrFormat("  [%6.1f, %6.1f) %6d %s\n", low + i * step, low + (i + 1) * step,
                             histogram[i], Bar(histogram[i], largest, 50)));
  }
}

// One bar chart in `area` of `image`.
void DrawBars(cv::Mat3b* image, const cv::Rect& area, const std::string& title,
              const std::vector<int64_t>& counts, const std::vector<std::string>& labels,
              int label_every) {
  const cv::Scalar ink(40, 40, 40), bar(180, 110, 40), grid(225, 225, 225);
  cv::putText(*image, title, {area.x, area.y + 16}, cv::FONT_HERSHEY_SIMPLEX, 0.5, ink, 1,
              cv::LINE_AA);
  const cv::Rect plot(area.x + 50, area.y + 28, area.width - 60, area.height - 60);
  const int64_t largest = std::max<int64_t>(1, *std::max_element(counts.begin(), counts.end()));
  for (int tick = 0; tick <= 4; ++tick) {
    const int y = plot.y + plot.height - plot.height * tick / 4;
    cv::line(*image, {plot.x, y}, {plot.x + plot.width, y}, grid);
    cv::putText(*image, absl::StrCat(largest * tick / 4), {area.x, y + 4}, cv::FONT_HERSHEY_SIMPLEX,
                0.35, ink, 1, cv::LINE_AA);
  }
  const double width = static_cast<double>(plot.width) / static_cast<double>(counts.size());
  for (size_t i = 0; i < counts.size(); ++i) {
    const int height = static_cast<int>(plot.height * counts[i] / largest);
    const int x0 = plot.x + static_cast<int>(i * width) + 1;
    const int x1 = plot.x + static_cast<int>((i + 1) * width) - 1;
    cv::rectangle(*image, {x0, plot.y + plot.height - height},
                  {std::max(x0, x1), plot.y + plot.height}, bar, cv::FILLED);
    if (i % static_cast<size_t>(label_every) == 0 && i < labels.size()) {
      cv::putText(*image, labels[i], {x0, plot.y + plot.height + 14}, cv::FONT_HERSHEY_SIMPLEX,
                  0.33, ink, 1, cv::LINE_AA);
    }
  }
}

std::vector<std::string> EdgeLabels(size_t count, double low, double step) {
  std::vector<std::string> labels;
  for (size_t i = 0; i < count; ++i) labels.push_back(absl::StrCat(std::lround(low + i * step)));
  return labels;
}

}  // namespace

DatasetStats ComputeDatasetStats(const std::vector<Pix3dSample>& samples,
                                 const DatasetStatsOptions& options) {
  DatasetStats stats;
  const double step = options.histogram_step_deg;
  stats.step_deg = step;
  stats.azimuth_histogram.assign(static_cast<size_t>(std::ceil(360.0 / step)), 0);
  stats.elevation_histogram.assign(static_cast<size_t>(std::ceil(180.0 / step)), 0);
  stats.inplane_histogram.assign(static_cast<size_t>(std::ceil(360.0 / step)), 0);
  stats.azimuth_bins.assign(static_cast<size_t>(options.grid.azimuth_bins), 0);
  stats.elevation_bins.assign(static_cast<size_t>(options.grid.elevation_bins), 0);
  stats.flags = {{"truncated", 0}, {"occluded", 0}, {"slightly_occluded", 0}};
  int64_t front = 0, low = 0;
  for (const Pix3dSample& sample : samples) {
    ++stats.samples;
    ++stats.per_category[sample.category];
    stats.flags["truncated"] += sample.truncated;
    stats.flags["occluded"] += sample.occluded;
    stats.flags["slightly_occluded"] += sample.slightly_occluded;
    const ViewAngles& angles = sample.angles;
    Count(angles.azimuth_deg, 0, step, &stats.azimuth_histogram);
    Count(angles.elevation_deg, -90, step, &stats.elevation_histogram);
    Count(angles.inplane_deg, -180, step, &stats.inplane_histogram);
    ++stats.azimuth_bins[static_cast<size_t>(options.grid.AzimuthBin(angles.azimuth_deg))];
    ++stats.elevation_bins[static_cast<size_t>(options.grid.ElevationBin(angles.elevation_deg))];
    if (angles.azimuth_deg <= 60 || angles.azimuth_deg >= 300) ++front;
    if (angles.elevation_deg >= 0 && angles.elevation_deg <= 40) ++low;
  }
  if (stats.samples > 0) {
    stats.front_fraction = static_cast<double>(front) / static_cast<double>(stats.samples);
    stats.low_elevation_fraction = static_cast<double>(low) / static_cast<double>(stats.samples);
  }
  return stats;
}

nlohmann::json StatsToJson(const DatasetStats& stats) {
  return {{"samples", stats.samples},
          {"per_category", stats.per_category},
          {"flags", stats.flags},
          {"histogram_step_deg", stats.step_deg},
          {"azimuth_histogram", {{"low_deg", 0}, {"counts", stats.azimuth_histogram}}},
          {"elevation_histogram", {{"low_deg", -90}, {"counts", stats.elevation_histogram}}},
          {"inplane_histogram", {{"low_deg", -180}, {"counts", stats.inplane_histogram}}},
          {"azimuth_bins", stats.azimuth_bins},
          {"elevation_bins", stats.elevation_bins},
          {"front_fraction", stats.front_fraction},
          {"low_elevation_fraction", stats.low_elevation_fraction}};
}

std::string StatsToText(const DatasetStats& stats) {
  std::string out = absl::StrCat(stats.samples, " samples\n\nper category\n");
  for (const auto& [category, count] : stats.per_category) {
    absl::StrAppend(&out, absl::StrFormat("  %-12s %6d\n", category, count));
  }
  absl::StrAppend(&out, "\nflags\n");
  for (const auto& [flag, count] : stats.flags) {
    absl::StrAppend(&out, absl::StrFormat("  %-18s %6d\n", flag, count));
  }
  absl::StrAppend(&out, "\n");
  AppendHistogram("azimuth (degrees)", stats.azimuth_histogram, 0, stats.step_deg, &out);
  AppendHistogram("elevation (degrees)", stats.elevation_histogram, -90, stats.step_deg, &out);
  AppendHistogram("in-plane (degrees)", stats.inplane_histogram, -180, stats.step_deg, &out);
  absl::StrAppend(&out, "\nspec bins: azimuth");
  for (const int64_t count : stats.azimuth_bins) absl::StrAppend(&out, " ", count);
  absl::StrAppend(&out, "; elevation");
  for (const int64_t count : stats.elevation_bins) absl::StrAppend(&out, " ", count);
  absl::StrAppend(&out, absl::StrFormat("\nazimuth within ±60° of the front: %.1f %%\n",
                                        100 * stats.front_fraction));
  absl::StrAppend(&out, absl::StrFormat("elevation in [0°, 40°]: %.1f %%\n",
                                        100 * stats.low_elevation_fraction));
  return out;
}

cv::Mat3b PlotStats(const DatasetStats& stats, const std::string& title) {
  constexpr int kWidth = 900, kPanel = 230;
  cv::Mat3b image(40 + 4 * kPanel, kWidth, cv::Vec3b(255, 255, 255));
  cv::putText(image, absl::StrCat(title, " (", stats.samples, " samples)"), {10, 26},
              cv::FONT_HERSHEY_SIMPLEX, 0.6, {0, 0, 0}, 1, cv::LINE_AA);
  std::vector<int64_t> categories;
  std::vector<std::string> names;
  for (const auto& [category, count] : stats.per_category) {
    names.push_back(category);
    categories.push_back(count);
  }
  if (categories.empty()) categories.push_back(0);
  DrawBars(&image, {0, 40, kWidth, kPanel}, "samples per category", categories, names, 1);
  DrawBars(&image, {0, 40 + kPanel, kWidth, kPanel}, "azimuth (degrees)", stats.azimuth_histogram,
           EdgeLabels(stats.azimuth_histogram.size(), 0, stats.step_deg), 3);
  DrawBars(&image, {0, 40 + 2 * kPanel, kWidth, kPanel}, "elevation (degrees)",
           stats.elevation_histogram,
           EdgeLabels(stats.elevation_histogram.size(), -90, stats.step_deg), 2);
  DrawBars(&image, {0, 40 + 3 * kPanel, kWidth, kPanel}, "in-plane rotation (degrees)",
           stats.inplane_histogram,
           EdgeLabels(stats.inplane_histogram.size(), -180, stats.step_deg), 3);
  return image;
}

}  // namespace dmask
