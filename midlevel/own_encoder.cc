#include "midlevel/own_encoder.h"

#include <torch/optim.h>
#include <torch/serialize.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <random>

#include "absl/strings/str_cat.h"
#include "dataset/pix3d.h"
#include "midlevel/feature_extractor.h"
#include "midlevel/object_crop.h"
#include "midlevel/proxy_tasks.h"
#include "midlevel/torch_file.h"
#include "util/check.h"
#include "util/file.h"
#include "util/hash.h"
#include "util/parallel.h"
#include "util/progress.h"
#include "util/status.h"

namespace dmask {
namespace {

// Version 2: batch normalization after every hidden convolution.
constexpr int kConfigVersion = 2;

int Strides(const OwnEncoderConfig& config) {
  return static_cast<int>(std::lround(std::log2(config.input_size / kFeatureSide)));
}

int WidthAt(const OwnEncoderConfig& config, int level) { return config.width << level; }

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

nlohmann::json ConfigJson(const OwnEncoderConfig& config) {
  return {{"kind", "dmask-encoder"},
          {"version", kConfigVersion},
          {"task", config.task},
          {"input_size", config.input_size},
          {"width", config.width}};
}

}  // namespace

absl::Status OwnEncoderConfig::Check() const {
  DMASK_RETURN_IF_ERROR(ProxyTaskChannels(task).status());
  if (input_size < 32 || input_size > 512 || (input_size & (input_size - 1)) != 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("input size must be a power of two in 32..512, got ", input_size));
  }
  if (width < 4 || width > 256) {
    return absl::InvalidArgumentError(absl::StrCat("width must be in 4..256, got ", width));
  }
  return absl::OkStatus();
}

int OwnEncoderConfig::target_channels() const {
  const absl::StatusOr<int> channels = ProxyTaskChannels(task);
  DMASK_CHECK(channels.ok());  // Check() first
  return *channels;
}

OwnEncoderImpl::OwnEncoderImpl(const OwnEncoderConfig& config) {
  torch::nn::Sequential stack;
  int channels = 3;
  for (int level = 0; level < Strides(config); ++level) {
    const int out = WidthAt(config, level);
    stack->push_back(torch::nn::Conv2d(
        torch::nn::Conv2dOptions(channels, out, 3).stride(2).padding(1).bias(false)));
    stack->push_back(torch::nn::BatchNorm2d(out));
    stack->push_back(torch::nn::ReLU());
    stack->push_back(
        torch::nn::Conv2d(torch::nn::Conv2dOptions(out, out, 3).padding(1).bias(false)));
    stack->push_back(torch::nn::BatchNorm2d(out));
    stack->push_back(torch::nn::ReLU());
    channels = out;
  }
  stack->push_back(torch::nn::Conv2d(torch::nn::Conv2dOptions(channels, kFeatureChannels, 1)));
  stack->push_back(torch::nn::Tanh());
  layers = register_module("layers", stack);
}

torch::Tensor OwnEncoderImpl::forward(const torch::Tensor& crops) { return layers->forward(crops); }

ProxyDecoderImpl::ProxyDecoderImpl(const OwnEncoderConfig& config) {
  torch::nn::Sequential stack;
  int channels = WidthAt(config, Strides(config) - 1);
  stack->push_back(torch::nn::Conv2d(
      torch::nn::Conv2dOptions(kFeatureChannels, channels, 3).padding(1).bias(false)));
  stack->push_back(torch::nn::BatchNorm2d(channels));
  stack->push_back(torch::nn::ReLU());
  for (int level = Strides(config) - 1; level >= 0; --level) {
    const int out = level > 0 ? WidthAt(config, level - 1) : config.width;
    stack->push_back(torch::nn::Upsample(torch::nn::UpsampleOptions()
                                             .scale_factor(std::vector<double>{2, 2})
                                             .mode(torch::kNearest)));
    stack->push_back(
        torch::nn::Conv2d(torch::nn::Conv2dOptions(channels, out, 3).padding(1).bias(false)));
    stack->push_back(torch::nn::BatchNorm2d(out));
    stack->push_back(torch::nn::ReLU());
    channels = out;
  }
  stack->push_back(torch::nn::Conv2d(
      torch::nn::Conv2dOptions(channels, config.target_channels(), 3).padding(1)));
  stack->push_back(torch::nn::Tanh());
  layers = register_module("layers", stack);
}

torch::Tensor ProxyDecoderImpl::forward(const torch::Tensor& features) {
  return layers->forward(features);
}

absl::Status MidlevelTrainingOptions::Check() const {
  DMASK_RETURN_IF_ERROR(encoder.Check());
  if (dataset.empty()) return absl::InvalidArgumentError("training needs --dataset DIR");
  if (out.empty()) return absl::InvalidArgumentError("training needs --out PATH");
  if (epochs < 1 || epochs > 1000) return absl::InvalidArgumentError("epochs must be in 1..1000");
  if (batch < 1 || batch > 1024) return absl::InvalidArgumentError("batch must be in 1..1024");
  if (!(learning_rate > 0 && learning_rate < 1)) {
    return absl::InvalidArgumentError("learning rate must be in (0, 1)");
  }
  if (!(validation > 0 && validation < 1)) {
    return absl::InvalidArgumentError("validation share must be in (0, 1)");
  }
  return absl::OkStatus();
}

bool IsOwnEncoder(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFile(path + ".json", 1 << 20);
  if (!text.ok()) return false;
  const nlohmann::json json = nlohmann::json::parse(*text, nullptr, false);
  return json.is_object() && json.value("kind", "") == "dmask-encoder";
}

absl::StatusOr<OwnEncoder> LoadOwnEncoder(const std::string& path, OwnEncoderConfig* config) {
  DMASK_ASSIGN_OR_RETURN(const std::string text, ReadFile(path + ".json", 1 << 20));
  const nlohmann::json json = nlohmann::json::parse(text, nullptr, false);
  if (!json.is_object() || json.value("kind", "") != "dmask-encoder") {
    return absl::InvalidArgumentError(absl::StrCat(path, ".json is not a dmask encoder config"));
  }
  if (json.value("version", 0) != kConfigVersion) {
    return absl::InvalidArgumentError(absl::StrCat(
        path, ".json: encoder version ", json.value("version", 0), ", this dmask reads ",
        kConfigVersion, " (retrain it with dmask train-midlevel)"));
  }
  config->task = json.value("task", "");
  config->input_size = json.value("input_size", 0);
  config->width = json.value("width", 0);
  if (absl::Status status = config->Check(); !status.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ".json: ", status.message()));
  }
  OwnEncoder encoder(*config);
  DMASK_RETURN_IF_ERROR(LoadTorch(encoder, path, "the encoder"));
  encoder->eval();
  return encoder;
}

absl::StatusOr<ProxyDecoder> LoadProxyDecoder(const std::string& path,
                                              const OwnEncoderConfig& config) {
  DMASK_RETURN_IF_ERROR(config.Check());
  ProxyDecoder decoder(config);
  const std::string file = path + ".decoder";
  if (!FileExists(file)) {
    return absl::NotFoundError(absl::StrCat(
        file,
        " is missing: the proxy decoder is written by dmask train-midlevel beside the encoder"));
  }
  DMASK_RETURN_IF_ERROR(LoadTorch(decoder, file, "the decoder"));
  decoder->eval();
  return decoder;
}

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
    nlohmann::json config = ConfigJson(options.encoder);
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
