#include "dataset/camera_table.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "util/file.h"
#include "util/status.h"

namespace dmask {

std::string CameraTableTsv(const std::vector<Pix3dSample>& samples, const std::string& source) {
  std::string rows;
  int64_t kept = 0, no_camera = 0, odd_lens = 0;
  for (const Pix3dSample& sample : samples) {
    const double box_side =
        std::max(sample.bbox[2] - sample.bbox[0], sample.bbox[3] - sample.bbox[1]);
    if (!sample.has_camera() || box_side <= 0) {
      ++no_camera;
      continue;
    }
    const double side = std::max(sample.width, sample.height);
    const double fov = 2 * std::atan(0.5 * side / sample.focal_px) * 180 / M_PI;
    if (fov < kMinFovDeg || fov > kMaxFovDeg) {
      ++odd_lens;
      continue;
    }
    ++kept;
    absl::StrAppendFormat(&rows, "%s\t%.2f\t%.2f\t%.2f\t%.2f\t%.3f\t%.4f\n", sample.category,
                          sample.angles.azimuth_deg, sample.angles.elevation_deg,
                          sample.angles.inplane_deg, fov, std::min(1.0, box_side / side),
                          static_cast<double>(sample.width) / sample.height);
  }
  return absl::StrCat(
      "# Cameras of ", source, " (dmask dataset stats --cameras-out): ", kept, " kept; left out ",
      no_camera, " without camera or box and ", odd_lens, " with a field of view outside [",
      kMinFovDeg, ", ", kMaxFovDeg,
      "] degrees.\n"
      "# category\tazimuth_deg\televation_deg\tinplane_deg\tfov_deg\tfill\taspect\n",
      rows);
}

absl::StatusOr<std::vector<CameraRow>> ParseCameraTable(const std::string& tsv,
                                                        const std::string& path) {
  std::vector<CameraRow> rows;
  int line_number = 0;
  for (absl::string_view line : absl::StrSplit(tsv, '\n')) {
    ++line_number;
    if (line.empty() || line[0] == '#') continue;
    const std::vector<std::string> fields = absl::StrSplit(line, '\t');
    CameraRow row;
    double* numbers[] = {&row.azimuth_deg, &row.elevation_deg, &row.inplane_deg,
                         &row.fov_deg,     &row.fill,          &row.aspect};
    bool ok = fields.size() == 7 && !fields[0].empty();
    for (size_t i = 0; ok && i < 6; ++i) {
      ok = absl::SimpleAtod(fields[i + 1], numbers[i]) && std::isfinite(*numbers[i]);
    }
    if (!ok || row.fov_deg < kMinFovDeg || row.fov_deg > kMaxFovDeg || row.fill <= 0 ||
        row.fill > 1 || row.aspect < 0.1 || row.aspect > 10) {
      return absl::InvalidArgumentError(absl::StrCat(
          path, ":", line_number, ": expected 'category azimuth elevation inplane fov(", kMinFovDeg,
          "..", kMaxFovDeg, ") fill(0..1] aspect(0.1..10)' separated by tabs"));
    }
    row.category = fields[0];
    rows.push_back(std::move(row));
  }
  if (rows.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": the camera table has no rows"));
  }
  return rows;
}

absl::StatusOr<std::vector<CameraRow>> ReadCameraTable(const std::string& path) {
  DMASK_ASSIGN_OR_RETURN(const std::string text, ReadFile(path, size_t{64} << 20));
  return ParseCameraTable(text, path);
}

}  // namespace dmask
