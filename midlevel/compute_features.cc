#include "midlevel/compute_features.h"

#include <chrono>
#include <cstring>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "codec/image_io.h"
#include "dataset/pix3d.h"
#include "midlevel/feature_file.h"
#include "util/hash.h"
#include "util/progress.h"
#include "util/status.h"

namespace dmask {
absl::StatusOr<FeatureComputeSummary> ComputeFeatures(const std::string& dataset_root,
                                                      const FeatureComputeOptions& options,
                                                      const std::string& out) {
  DMASK_RETURN_IF_ERROR(options.Check());
  const auto start = std::chrono::steady_clock::now();
  Pix3dFilter filter;
  filter.drop_missing_files = options.skip_missing;
  DMASK_ASSIGN_OR_RETURN(const Pix3dDataset dataset,
                         OpenPix3dDataset(dataset_root, options.annotations, filter));
  std::vector<std::unique_ptr<FeatureExtractor>> extractors;
  FeatureFileHeader header;
  for (const EncoderSpec& spec : options.encoders) {
    DMASK_ASSIGN_OR_RETURN(auto extractor, FeatureExtractor::Create(spec));
    DMASK_ASSIGN_OR_RETURN(const Hash128 hash, HashFile(spec.path));
    header.tasks.push_back(spec.task);
    header.encoders.push_back({{"task", spec.task},
                               {"path", spec.path},
                               {"hash", hash.ToHex()},
                               {"input_size", extractor->spec().input_size}});
    extractors.push_back(std::move(extractor));
  }
  header.channels = kFeatureChannels * static_cast<int>(extractors.size());
  header.side = kFeatureSide;
  header.margin = options.margin;
  header.mirrored = options.mirror;
  header.source = absl::StrCat(
      dataset_root, " (", options.annotations.empty() ? "pix3d.json" : options.annotations, ")");
  for (const Pix3dSample& sample : dataset.samples) header.images.push_back(sample.image);
  FeatureFileWriter writer;
  DMASK_RETURN_IF_ERROR(writer.Open(out, header));

  const int64_t count = static_cast<int64_t>(dataset.samples.size());
  std::unique_ptr<ProgressBar> progress;
  if (options.progress) progress = std::make_unique<ProgressBar>("features", count);
  for (int64_t first = 0; first < count; first += options.batch) {
    const int64_t n = std::min<int64_t>(options.batch, count - first);
    std::map<int, torch::Tensor> crops_by_size;  // encoders of one size share their crops
    std::vector<torch::Tensor> outputs;
    for (const auto& extractor : extractors) {
      const int size = extractor->spec().input_size;
      torch::Tensor& crops = crops_by_size[size];
      if (!crops.defined()) {
        ObjectCropOptions crop_options;
        crop_options.size = size;
        crop_options.margin = options.margin;
        crops = torch::empty({n, 3, size, size});
        for (int64_t k = 0; k < n; ++k) {
          const Pix3dSample& sample = dataset.samples[static_cast<size_t>(first + k)];
          DMASK_ASSIGN_OR_RETURN(cv::Mat3f crop,
                                 CropSampleImage(dataset, sample, sample.image, crop_options));
          if (options.mirror) cv::flip(crop, crop, 1);
          CropToChannels(crop, crops[k]);
        }
      }
      DMASK_ASSIGN_OR_RETURN(torch::Tensor features, extractor->Extract(crops));
      outputs.push_back(std::move(features));
    }
    const torch::Tensor all = torch::cat(outputs, 1).contiguous();
    for (int64_t k = 0; k < n; ++k) {
      DMASK_RETURN_IF_ERROR(writer.Append(all[k].data_ptr<float>()));
    }
    if (progress) progress->Advance(n);
  }
  DMASK_RETURN_IF_ERROR(writer.Commit());
  FeatureComputeSummary summary;
  summary.images = count;
  summary.skipped_missing = dataset.dropped_missing;
  summary.channels = header.channels;
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace dmask
