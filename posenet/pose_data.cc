#include "posenet/pose_data.h"

#include <cstring>
#include <unordered_map>

#include "absl/strings/str_cat.h"
#include "midlevel/feature_extractor.h"
#include "midlevel/feature_file.h"
#include "midlevel/object_crop.h"
#include "midlevel/proxy_tasks.h"
#include "util/parallel.h"
#include "util/status.h"

namespace dmask {

PoseSamples PoseSamples::Select(const std::vector<int64_t>& rows) const {
  PoseSamples out;
  out.grid = grid;
  const torch::Tensor index = torch::tensor(rows, torch::kLong);
  out.features = features.index_select(0, index);
  out.azimuth = azimuth.index_select(0, index);
  out.elevation = elevation.index_select(0, index);
  out.crop_margin = crop_margin;
  out.encoders = encoders;
  out.mirrored = mirrored;
  if (masks.defined()) out.masks = masks.index_select(0, index);
  if (stage1_masks.defined()) out.stage1_masks = stage1_masks.index_select(0, index);
  for (const int64_t row : rows) {
    const size_t r = static_cast<size_t>(row);
    out.accepted_azimuth.push_back(accepted_azimuth[r]);
    out.angles.push_back(angles[r]);
    out.images.push_back(images[r]);
    out.categories.push_back(categories[r]);
    out.models.push_back(models[r]);
    if (!mask_paths.empty()) out.mask_paths.push_back(mask_paths[r]);
  }
  return out;
}

namespace {

// The labels and names of every sample; the inputs are the caller's.
PoseSamples Labelled(const std::vector<Pix3dSample>& samples, const GridSpec& grid) {
  const int64_t count = static_cast<int64_t>(samples.size());
  PoseSamples out;
  out.grid = grid;
  out.azimuth = torch::empty({count}, torch::kLong);
  out.elevation = torch::empty({count}, torch::kLong);
  auto azimuth = out.azimuth.accessor<int64_t, 1>();
  auto elevation = out.elevation.accessor<int64_t, 1>();
  for (int64_t i = 0; i < count; ++i) {
    const Pix3dSample& sample = samples[static_cast<size_t>(i)];
    const PoseLabels labels = LabelsFor(sample.angles, grid);
    azimuth[i] = labels.azimuth_bin;
    elevation[i] = labels.elevation_bin;
    out.accepted_azimuth.push_back(labels.accepted_azimuth_bins);
    out.angles.push_back(sample.angles);
    out.images.push_back(sample.image);
    out.categories.push_back(sample.category);
    out.models.push_back(sample.model);
  }
  return out;
}

}  // namespace

absl::StatusOr<PoseSamples> LoadPoseSamples(const std::string& dataset_root,
                                            const std::string& annotations,
                                            const std::string& features, const GridSpec& grid) {
  const std::string annotation_file =
      annotations.empty() ? dataset_root + "/pix3d.json" : annotations;
  DMASK_ASSIGN_OR_RETURN(const std::vector<Pix3dSample> samples,
                         ReadPix3dAnnotations(annotation_file));
  if (samples.empty())
    return absl::InvalidArgumentError(absl::StrCat(annotation_file, ": no samples"));
  DMASK_ASSIGN_OR_RETURN(const FeatureFile file, FeatureFile::Open(features));
  std::unordered_map<std::string, size_t> record_of;
  for (size_t i = 0; i < file.header().images.size(); ++i) record_of[file.header().images[i]] = i;
  const FeatureFileHeader& header = file.header();
  PoseSamples out = Labelled(samples, grid);
  out.crop_margin = header.margin;
  out.encoders = header.encoders;
  out.mirrored = header.mirrored;
  out.features = torch::empty({out.size(), header.channels, header.side, header.side});
  for (int64_t i = 0; i < out.size(); ++i) {
    const std::string& image = samples[static_cast<size_t>(i)].image;
    const auto it = record_of.find(image);
    if (it == record_of.end()) {
      return absl::NotFoundError(absl::StrCat(features, " has no features of ", image,
                                              " (made from ", header.source, ")"));
    }
    DMASK_RETURN_IF_ERROR(file.Read(it->second, out.features[i].data_ptr<float>()));
  }
  return out;
}

absl::StatusOr<PoseSamples> LoadRgbPoseSamples(const std::string& dataset_root,
                                               const std::string& annotations, const GridSpec& grid,
                                               int size, int threads) {
  DMASK_ASSIGN_OR_RETURN(const Pix3dDataset dataset, OpenPix3dDataset(dataset_root, annotations));
  if (dataset.samples.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(dataset_root, ": no samples"));
  }
  ObjectCropOptions crop;
  crop.size = size;
  DMASK_RETURN_IF_ERROR(crop.Check());
  PoseSamples out = Labelled(dataset.samples, grid);
  out.crop_margin = crop.margin;
  out.features = torch::empty({out.size(), 3, size, size});
  std::vector<absl::Status> errors(dataset.samples.size());
  ParallelFor(out.size(), threads, [&](int64_t i, int) {
    const Pix3dSample& sample = dataset.samples[static_cast<size_t>(i)];
    absl::StatusOr<cv::Mat3f> rgb = CropSampleImage(dataset, sample, sample.image, crop);
    if (!rgb.ok()) {
      errors[static_cast<size_t>(i)] = rgb.status();
      return;
    }
    CropToChannels(*rgb, out.features[i]);
  });
  for (const absl::Status& error : errors) DMASK_RETURN_IF_ERROR(error);
  return out;
}

torch::Tensor MaskRows(const torch::Tensor& masks, const torch::Tensor& rows) {
  if (!masks.defined()) return {};
  return masks.index_select(0, rows).to(torch::kFloat) / 255.0;
}

absl::Status LoadSampleMasks(const std::string& dataset_root, const std::string& annotations,
                             int side, int threads, PoseSamples* samples, torch::Tensor* into) {
  if (into == nullptr && samples->stage1_masks.defined() && samples->stage1_masks.size(2) == side) {
    samples->masks = samples->stage1_masks;  // read-only from here on: one decode serves both
    return absl::OkStatus();
  }
  DMASK_ASSIGN_OR_RETURN(const Pix3dDataset dataset, OpenPix3dDataset(dataset_root, annotations));
  if (static_cast<int64_t>(dataset.samples.size()) != samples->size()) {
    return absl::InvalidArgumentError(
        absl::StrCat(dataset_root, ": the annotations changed since the samples were loaded"));
  }
  ObjectCropOptions crop;
  crop.size = side;
  crop.margin = samples->crop_margin;
  DMASK_RETURN_IF_ERROR(crop.Check());
  torch::Tensor& masks = into != nullptr ? *into : samples->masks;
  masks = torch::empty({samples->size(), 1, side, side}, torch::kUInt8);
  samples->mask_paths.assign(dataset.samples.size(), "");
  std::vector<absl::Status> errors(dataset.samples.size());
  ParallelFor(static_cast<int64_t>(dataset.samples.size()), threads, [&](int64_t i, int) {
    Pix3dSample sample = dataset.samples[static_cast<size_t>(i)];
    const auto predicted = sample.extra.find("predicted_mask");
    if (predicted != sample.extra.end()) sample.mask = predicted->second;
    samples->mask_paths[static_cast<size_t>(i)] = dataset.PathOf(sample.mask);
    absl::StatusOr<cv::Mat1f> mask = CropSampleMask(dataset, sample, crop);
    if (!mask.ok()) {
      errors[static_cast<size_t>(i)] = mask.status();
      return;
    }
    cv::Mat1b bytes;
    mask->convertTo(bytes, CV_8U, 255.0);
    std::memcpy(masks[i].data_ptr<uint8_t>(), bytes.data,
                static_cast<size_t>(side) * static_cast<size_t>(side));
  });
  for (const absl::Status& error : errors) DMASK_RETURN_IF_ERROR(error);
  return absl::OkStatus();
}

}  // namespace dmask
