#pragma once

// Summary statistics of a pose dataset: samples per category and the
// azimuth, elevation and in-plane distributions, as text, JSON or a plot.

#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "dataset/pix3d.h"

namespace dmask {

struct DatasetStatsOptions {
  GridSpec grid;                     // the spec's bins, counted per sample
  double histogram_step_deg = 10.0;  // width of the fine histograms
};

struct DatasetStats {
  int64_t samples = 0;
  std::map<std::string, int64_t> per_category;
  std::map<std::string, int64_t> flags;  // truncated, occluded, slightly_occluded
  // Counts over [0, 360) (azimuth), [−90, 90] (elevation), (−180, 180]
  // (in-plane), in steps of histogram_step_deg.
  std::vector<int64_t> azimuth_histogram, elevation_histogram, inplane_histogram;
  std::vector<int64_t> azimuth_bins, elevation_bins;  // the spec's bins
  // The spec's description of Pix3D: cameras mostly in front (azimuth within
  // ±60° of 0) and mostly low (elevation in [0°, 40°]).
  double front_fraction = 0;
  double low_elevation_fraction = 0;
  double step_deg = 10;
};

DatasetStats ComputeDatasetStats(const std::vector<Pix3dSample>& samples,
                                 const DatasetStatsOptions& options);
nlohmann::json StatsToJson(const DatasetStats& stats);
std::string StatsToText(const DatasetStats& stats);
// Bar charts of the three histograms and the category counts, one image.
cv::Mat3b PlotStats(const DatasetStats& stats, const std::string& title);

}  // namespace dmask
