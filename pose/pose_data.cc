#include "pose/pose_data.h"

#include <unordered_map>

#include "absl/strings/str_cat.h"
#include "midlevel/feature_file.h"
#include "util/status.h"

namespace dmask {

PoseSamples PoseSamples::Select(const std::vector<int64_t>& rows) const {
  PoseSamples out;
  out.grid = grid;
  const torch::Tensor index = torch::tensor(rows, torch::kLong);
  out.features = features.index_select(0, index);
  out.azimuth = azimuth.index_select(0, index);
  out.elevation = elevation.index_select(0, index);
  for (const int64_t row : rows) {
    const size_t r = static_cast<size_t>(row);
    out.accepted_azimuth.push_back(accepted_azimuth[r]);
    out.images.push_back(images[r]);
    out.categories.push_back(categories[r]);
  }
  return out;
}

absl::StatusOr<PoseSamples> LoadPoseSamples(const std::string& dataset_root,
                                            const std::string& annotations,
                                            const std::string& features, const GridSpec& grid) {
  const std::string annotation_file =
      annotations.empty() ? dataset_root + "/pix3d.json" : annotations;
  DMASK_ASSIGN_OR_RETURN(const std::vector<Pix3dSample> samples,
                         ReadPix3dAnnotations(annotation_file));
  DMASK_ASSIGN_OR_RETURN(const FeatureFile file, FeatureFile::Open(features));
  std::unordered_map<std::string, size_t> record_of;
  for (size_t i = 0; i < file.header().images.size(); ++i) record_of[file.header().images[i]] = i;
  const int64_t count = static_cast<int64_t>(samples.size());
  if (count == 0) return absl::InvalidArgumentError(absl::StrCat(annotation_file, ": no samples"));
  const FeatureFileHeader& header = file.header();
  PoseSamples out;
  out.grid = grid;
  out.features = torch::empty({count, header.channels, header.side, header.side});
  out.azimuth = torch::empty({count}, torch::kLong);
  out.elevation = torch::empty({count}, torch::kLong);
  auto azimuth = out.azimuth.accessor<int64_t, 1>();
  auto elevation = out.elevation.accessor<int64_t, 1>();
  for (int64_t i = 0; i < count; ++i) {
    const Pix3dSample& sample = samples[static_cast<size_t>(i)];
    const auto it = record_of.find(sample.image);
    if (it == record_of.end()) {
      return absl::NotFoundError(absl::StrCat(features, " has no features of ", sample.image,
                                              " (made from ", header.source, ")"));
    }
    DMASK_RETURN_IF_ERROR(file.Read(it->second, out.features[i].data_ptr<float>()));
    const PoseLabels labels = LabelsFor(sample.angles, grid);
    azimuth[i] = labels.azimuth_bin;
    elevation[i] = labels.elevation_bin;
    out.accepted_azimuth.push_back(labels.accepted_azimuth_bins);
    out.images.push_back(sample.image);
    out.categories.push_back(sample.category);
  }
  return out;
}

}  // namespace dmask
