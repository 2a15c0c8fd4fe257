#include "dataset/view_prior.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "renderer/camera.h"
#include "util/status.h"

namespace dmask {
namespace {

// Whether `step` divides `span` into a whole number of bins.
bool Divides(double step, double span) {
  const double bins = span / step;
  return step > 0 && std::abs(bins - std::round(bins)) < 1e-9;
}

int BinOf(double value, double low, double step, int bins) {
  return std::clamp(static_cast<int>(std::floor((value - low) / step)), 0, bins - 1);
}

// ln((count + pseudo) / (total + bins·pseudo) · bins) per bin.
std::vector<double> LogRatios(const std::vector<int>& counts, double pseudo_count) {
  double total = 0;
  for (const int count : counts) total += count + pseudo_count;
  std::vector<double> ratios;
  ratios.reserve(counts.size());
  for (const int count : counts) {
    ratios.push_back(std::log((count + pseudo_count) / total * static_cast<double>(counts.size())));
  }
  return ratios;
}

}  // namespace

absl::Status ViewPriorOptions::Check() const {
  if (!Divides(azimuth_step, 360)) {
    return absl::InvalidArgumentError(
        absl::StrCat("view prior azimuth_step must divide 360 degrees, got ", azimuth_step));
  }
  if (!Divides(elevation_step, 180)) {
    return absl::InvalidArgumentError(
        absl::StrCat("view prior elevation_step must divide 180 degrees, got ", elevation_step));
  }
  if (!(pseudo_count > 0) || !std::isfinite(pseudo_count)) {
    return absl::InvalidArgumentError(
        absl::StrCat("view prior pseudo_count must be > 0, got ", pseudo_count));
  }
  return absl::OkStatus();
}

absl::StatusOr<ViewPrior> ViewPrior::Create(const std::vector<CameraRow>& rows,
                                            const ViewPriorOptions& options) {
  DMASK_RETURN_IF_ERROR(options.Check());
  const int azimuth_bins = static_cast<int>(std::lround(360 / options.azimuth_step));
  const int elevation_bins = static_cast<int>(std::lround(180 / options.elevation_step));
  std::map<std::string, std::pair<std::vector<int>, std::vector<int>>> counts;
  for (const CameraRow& row : rows) {
    auto& [azimuth, elevation] = counts[row.category];
    azimuth.resize(static_cast<size_t>(azimuth_bins));
    elevation.resize(static_cast<size_t>(elevation_bins));
    ++azimuth[static_cast<size_t>(
        BinOf(WrapAzimuth(row.azimuth_deg), 0, options.azimuth_step, azimuth_bins))];
    ++elevation[static_cast<size_t>(
        BinOf(row.elevation_deg, -90, options.elevation_step, elevation_bins))];
  }
  ViewPrior prior;
  prior.options_ = options;
  for (const auto& [name, histograms] : counts) {
    Category& category = prior.categories_[name];
    for (const int count : histograms.first) category.rows += count;
    category.azimuth = LogRatios(histograms.first, options.pseudo_count);
    category.elevation = LogRatios(histograms.second, options.pseudo_count);
  }
  return prior;
}

absl::StatusOr<ViewPrior> ViewPrior::Read(const std::string& camera_table,
                                          const ViewPriorOptions& options) {
  DMASK_ASSIGN_OR_RETURN(const std::vector<CameraRow> rows, ReadCameraTable(camera_table));
  return Create(rows, options);
}

double ViewPrior::LogRatio(const std::string& category, double azimuth_deg,
                           double elevation_deg) const {
  const auto found = categories_.find(category);
  if (found == categories_.end()) return 0;
  const Category& histograms = found->second;
  const int azimuth_bins = static_cast<int>(histograms.azimuth.size());
  const int elevation_bins = static_cast<int>(histograms.elevation.size());
  return histograms.azimuth[static_cast<size_t>(
             BinOf(WrapAzimuth(azimuth_deg), 0, options_.azimuth_step, azimuth_bins))] +
         histograms.elevation[static_cast<size_t>(
             BinOf(elevation_deg, -90, options_.elevation_step, elevation_bins))];
}

std::map<std::string, int> ViewPrior::Counts() const {
  std::map<std::string, int> counts;
  for (const auto& [name, category] : categories_) counts[name] = category.rows;
  return counts;
}

}  // namespace dmask
