#include "midlevel/encoder_training.h"

#include <torch/optim.h>

#include <algorithm>
#include <chrono>
#include <limits>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <random>
#include <vector>

#include "absl/strings/str_cat.h"
#include "dataset/pix3d.h"
#include "midlevel/feature_extractor.h"
#include "midlevel/object_crop.h"
#include "midlevel/own_encoder.h"
#include "midlevel/proxy_tasks.h"
#include "midlevel/torch_file.h"
#include "util/file.h"
#include "util/hash.h"
#include "util/parallel.h"
#include "util/progress.h"
#include "util/status.h"

namespace dmask {
namespace {

// The images and proxy targets of a dataset, cropped once, in memory.
struct ProxyData {
  torch::Tensor inputs;   // N×3×S×S
  torch::Tensor targets;  // N×C×S×S
};

absl::StatusOr<ProxyData> LoadProxyData(const Pix3dDataset& dataset,
                                        const std::vector<size_t>& members,
                                        const OwnEncoderConfig& config, int threads,
                                        bool progress_bar) {
  const int64_t count = static_cast<int64_t>(members.size());
  const int size = config.input_size;
  ProxyData data;
  data.inputs = torch::empty({count, 3, size, size});
  data.targets = torch::empty({count, config.target_channels(), size, size});
  ObjectCropOptions crop;
  crop.size = size;
  std::unique_ptr<ProgressBar> progress;
  if (progress_bar) progress = std::make_unique<ProgressBar>("crops", count);
  std::mutex mutex;
  absl::Status failure;
  ParallelFor(count, threads, [&](int64_t k, int) {
    const Pix3dSample& sample = dataset.samples[members[static_cast<size_t>(k)]];
    absl::StatusOr<cv::Mat3f> image = CropSampleImage(dataset, sample, sample.image, crop);
    absl::StatusOr<cv::Mat> target = CropProxyTarget(dataset, sample, config.task, crop);
    absl::Status status = image.ok() ? target.status() : image.status();
    if (status.ok()) {
      CropToChannels(*image, data.inputs[k]);
      CropToChannels(*target, data.targets[k]);
    }
    if (!status.ok()) {
      std::lock_guard<std::mutex> lock(mutex);
      if (failure.ok()) failure = status;
    }
    if (progress) progress->Advance();
  });
  if (!failure.ok()) return failure;
  return data;
}

double Loss(OwnEncoder& encoder, ProxyDecoder& decoder, const ProxyData& data, int batch) {
  torch::NoGradGuard no_grad;
  encoder->eval();
  decoder->eval();
  double total = 0;
  const int64_t count = data.inputs.size(0);
  for (int64_t first = 0; first < count; first += batch) {
    const int64_t n = std::min<int64_t>(batch, count - first);
    const torch::Tensor prediction =
        decoder->forward(encoder->forward(data.inputs.slice(0, first, first + n)));
    total += torch::l1_loss(prediction, data.targets.slice(0, first, first + n)).item<double>() * n;
  }
  return count > 0 ? total / count : 0;
}

}  // namespace

absl::StatusOr<MidlevelTrainingSummary> TrainMidlevelEncoder(
    const MidlevelTrainingOptions& options) {
  DMASK_RETURN_IF_ERROR(options.Check());
  const auto start = std::chrono::steady_clock::now();
  const int threads = options.threads > 0 ? options.threads : HardwareThreads();
  torch::set_num_threads(threads);
  DMASK_ASSIGN_OR_RETURN(const Pix3dDataset dataset,
                         OpenPix3dDataset(options.dataset, options.annotations));
  // Validation images by a seeded hash of the image path.
  std::vector<size_t> train, validation;
  for (size_t i = 0; i < dataset.samples.size(); ++i) {
    const std::string& image = dataset.samples[i].image;
    const double draw = static_cast<double>(Checksum64(image.data(), image.size()) ^
                                            (options.seed * 0x9E3779B97F4A7C15ull)) /
                        18446744073709551616.0;
    (draw < options.validation ? validation : train).push_back(i);
  }
  if (train.empty() || validation.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat(options.dataset, ": ", dataset.samples.size(),
                     " images are too few to keep a validation part apart (", train.size(),
                     " train, ", validation.size(), " validation)"));
  }
  DMASK_ASSIGN_OR_RETURN(const ProxyData train_data,
                         LoadProxyData(dataset, train, options.encoder, threads, options.progress));
  DMASK_ASSIGN_OR_RETURN(const ProxyData validation_data,
                         LoadProxyData(dataset, validation, options.encoder, threads, false));
  MidlevelTrainingSummary summary;
  summary.train_images = static_cast<int64_t>(train.size());
  summary.validation_images = static_cast<int64_t>(validation.size());
  try {
    torch::manual_seed(options.seed);
    OwnEncoder encoder(options.encoder);
    ProxyDecoder decoder(options.encoder);
    std::vector<torch::Tensor> parameters = encoder->parameters();
    for (const torch::Tensor& p : decoder->parameters()) parameters.push_back(p);
    torch::optim::Adam optimizer(parameters, torch::optim::AdamOptions(options.learning_rate));
    std::mt19937_64 random(options.seed);
    std::vector<int64_t> order(train.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int64_t>(i);
    double best = std::numeric_limits<double>::infinity();
    std::unique_ptr<ProgressBar> progress;
    if (options.progress) {
      progress = std::make_unique<ProgressBar>(absl::StrCat("train ", options.encoder.task),
                                               options.epochs);
    }
    for (int epoch = 0; epoch < options.epochs; ++epoch) {
      encoder->train();
      decoder->train();
      std::shuffle(order.begin(), order.end(), random);
      double epoch_loss = 0;
      for (size_t first = 0; first < order.size(); first += static_cast<size_t>(options.batch)) {
        const size_t n = std::min(order.size() - first, static_cast<size_t>(options.batch));
        const torch::Tensor index =
            torch::from_blob(order.data() + first, {static_cast<int64_t>(n)}, torch::kLong).clone();
        const torch::Tensor inputs = train_data.inputs.index_select(0, index);
        const torch::Tensor targets = train_data.targets.index_select(0, index);
        optimizer.zero_grad();
        const torch::Tensor loss =
            torch::l1_loss(decoder->forward(encoder->forward(inputs)), targets);
        loss.backward();
        optimizer.step();
        epoch_loss += loss.item<double>() * static_cast<double>(n);
      }
      summary.train_loss.push_back(epoch_loss / static_cast<double>(order.size()));
      summary.validation_loss.push_back(Loss(encoder, decoder, validation_data, options.batch));
      if (summary.validation_loss.back() < best) {
        best = summary.validation_loss.back();
        DMASK_RETURN_IF_ERROR(SaveTorchAtomically(encoder, options.out));
        DMASK_RETURN_IF_ERROR(SaveTorchAtomically(decoder, options.out + ".decoder"));
      }
      if (progress) progress->Advance();
    }
    nlohmann::json config = OwnEncoderConfigJson(options.encoder);
    config["train_loss"] = summary.train_loss;
    config["validation_loss"] = summary.validation_loss;
    config["dataset"] = options.dataset;
    config["annotations"] = options.annotations;
    config["seed"] = options.seed;
    DMASK_RETURN_IF_ERROR(WriteFileAtomically(options.out + ".json", config.dump(2) + "\n"));
  } catch (const c10::Error& error) {
    return absl::InternalError(absl::StrCat("training failed: ", error.what_without_backtrace()));
  }
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace dmask
