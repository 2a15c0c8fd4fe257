#include "synth/camera_prior.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "util/file.h"
#include "util/status.h"

namespace dmask {

extern const char kBuiltInCameraPriorTsv[];

std::string CameraPriorTsv(const std::vector<Pix3dSample>& samples, const std::string& source) {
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
    // Some Pix3D annotations give focal lengths of metres (fields of view
    // under a degree): not a photograph's lens, so not a camera to copy.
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

absl::StatusOr<CameraPrior> CameraPrior::Parse(const std::string& tsv, const std::string& path) {
  CameraPrior prior;
  int line_number = 0;
  for (absl::string_view line : absl::StrSplit(tsv, '\n')) {
    ++line_number;
    if (line.empty() || line[0] == '#') continue;
    const std::vector<std::string> fields = absl::StrSplit(line, '\t');
    CameraDraw row;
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
    prior.rows_.push_back(std::move(row));
  }
  if (prior.rows_.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": the camera table has no rows"));
  }
  return prior;
}

absl::StatusOr<CameraPrior> CameraPrior::Read(const std::string& path) {
  DMASK_ASSIGN_OR_RETURN(const std::string text, ReadFile(path, size_t{64} << 20));
  return Parse(text, path);
}

const CameraPrior& CameraPrior::BuiltIn() {
  static const CameraPrior* const kPrior = [] {
    auto parsed = Parse(kBuiltInCameraPriorTsv, "built-in camera table");
    return new CameraPrior(*std::move(parsed));  // Checked by tests.
  }();
  return *kPrior;
}

absl::StatusOr<CameraDraw> CameraPrior::Draw(const std::vector<std::string>& categories,
                                             bool uniform_pose, std::mt19937_64* random,
                                             double jitter_deg) const {
  std::vector<size_t> candidates;
  for (size_t i = 0; i < rows_.size(); ++i) {
    if (categories.empty() ||
        std::find(categories.begin(), categories.end(), rows_[i].category) != categories.end()) {
      candidates.push_back(i);
    }
  }
  if (candidates.empty()) {
    return absl::NotFoundError("no camera in the camera table is of the libraries' categories");
  }
  std::uniform_int_distribution<size_t> pick(0, candidates.size() - 1);
  std::uniform_real_distribution<double> unit(-1, 1);
  CameraDraw draw = rows_[candidates[pick(*random)]];
  if (uniform_pose) {
    draw.azimuth_deg = 180 * (unit(*random) + 1);
    draw.elevation_deg = 30 * (unit(*random) + 1);
  } else {
    draw.azimuth_deg += jitter_deg * unit(*random);
    draw.elevation_deg += 0.5 * jitter_deg * unit(*random);
  }
  draw.azimuth_deg = std::fmod(draw.azimuth_deg + 360.0, 360.0);
  draw.inplane_deg += 0.5 * jitter_deg * unit(*random);
  return draw;
}

}  // namespace dmask
