#include "midlevel/encoder_training.h"

#include <torch/optim.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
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
  torch::Tensor masks;    // N×1×S×S, the visible masks; only for an object weight
};

absl::StatusOr<ProxyData> LoadProxyData(const Pix3dDataset& dataset,
                                        const std::vector<size_t>& members,
                                        const OwnEncoderConfig& config, bool with_masks,
                                        int threads, bool progress_bar) {
  const int64_t count = static_cast<int64_t>(members.size());
  const int size = config.input_size;
  ProxyData data;
  data.inputs = torch::empty({count, 3, size, size});
  data.targets = torch::empty({count, config.target_channels(), size, size});
  if (with_masks) data.masks = torch::empty({count, 1, size, size});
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
    absl::StatusOr<cv::Mat1f> mask = cv::Mat1f();
    if (status.ok() && with_masks) {
      mask = CropSampleMask(dataset, sample, crop);
      status = mask.status();
    }
    if (status.ok()) {
      CropToChannels(*image, data.inputs[k]);
      CropToChannels(*target, data.targets[k]);
      if (with_masks) CropToChannels(*mask, data.masks[k]);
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

// L1 over the crop, plus `object_weight` × L1 over the object's pixels (`masks`).
torch::Tensor ProxyLoss(const torch::Tensor& prediction, const torch::Tensor& targets,
                        const torch::Tensor& masks, double object_weight) {
  torch::Tensor crop = torch::l1_loss(prediction, targets);
  if (object_weight == 0) return crop;
  const torch::Tensor per_pixel = (prediction - targets).abs().mean(1, /*keepdim=*/true);
  const torch::Tensor object = (per_pixel * masks).sum() / masks.sum().clamp_min(1);
  return crop + object_weight * object;
}

torch::Tensor Rows(const torch::Tensor& tensor, const torch::Tensor& index) {
  return tensor.defined() ? tensor.index_select(0, index) : tensor;
}

// What PATH.json records of a training: the encoder's config and what it was trained on.
nlohmann::json TrainedWithJson(const MidlevelTrainingOptions& options) {
  nlohmann::json json = OwnEncoderConfigJson(options.encoder);
  json["dataset"] = options.dataset;
  json["annotations"] = options.annotations;
  json["seed"] = options.seed;
  // Only when set, so that encoders trained before these options existed match their
  // checkpoints.
  if (options.object_weight > 0) json["object_weight"] = options.object_weight;
  if (options.mirror) json["mirror"] = true;
  return json;
}

double Loss(OwnEncoder& encoder, ProxyDecoder& decoder, const ProxyData& data, int batch,
            double object_weight) {
  torch::NoGradGuard no_grad;
  encoder->eval();
  decoder->eval();
  double total = 0;
  const int64_t count = data.inputs.size(0);
  for (int64_t first = 0; first < count; first += batch) {
    const int64_t n = std::min<int64_t>(batch, count - first);
    const torch::Tensor prediction =
        decoder->forward(encoder->forward(data.inputs.slice(0, first, first + n)));
    const torch::Tensor masks =
        data.masks.defined() ? data.masks.slice(0, first, first + n) : data.masks;
    total += ProxyLoss(prediction, data.targets.slice(0, first, first + n), masks, object_weight)
                 .item<double>() *
             n;
  }
  return count > 0 ? total / count : 0;
}

}  // namespace

torch::Tensor MirrorProxyTargets(const std::string& task, const torch::Tensor& targets) {
  torch::Tensor mirrored = targets.flip({3});
  const torch::Tensor hit = (mirrored != -1).any(1, /*keepdim=*/true);
  for (const int channel : MirrorNegatedChannels(task)) {
    const torch::Tensor plane = mirrored.narrow(1, channel, 1);
    plane.copy_(torch::where(hit, -plane, plane));
  }
  return mirrored;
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
  const bool with_masks = options.object_weight > 0;
  DMASK_ASSIGN_OR_RETURN(
      const ProxyData train_data,
      LoadProxyData(dataset, train, options.encoder, with_masks, threads, options.progress));
  DMASK_ASSIGN_OR_RETURN(
      const ProxyData validation_data,
      LoadProxyData(dataset, validation, options.encoder, with_masks, threads, false));
  MidlevelTrainingSummary summary;
  summary.train_images = static_cast<int64_t>(train.size());
  summary.validation_images = static_cast<int64_t>(validation.size());
  // What a checkpoint must agree with to be resumed (not epochs, threads or progress: a
  // run with more epochs continues one).
  nlohmann::json run = TrainedWithJson(options);
  run["batch"] = options.batch;
  run["learning_rate"] = options.learning_rate;
  run["validation"] = options.validation;
  const std::string checkpoint_json = options.out + ".checkpoint.json";
  const auto checkpoint = [&](int epoch, const char* what) {
    return absl::StrCat(options.out, ".", what, "-", epoch);
  };
  try {
    torch::manual_seed(options.seed);
    OwnEncoder encoder(options.encoder);
    ProxyDecoder decoder(options.encoder);
    std::vector<torch::Tensor> parameters = encoder->parameters();
    for (const torch::Tensor& p : decoder->parameters()) parameters.push_back(p);
    torch::optim::Adam optimizer(parameters, torch::optim::AdamOptions(options.learning_rate));
    std::mt19937_64 random(options.seed);
    double best = std::numeric_limits<double>::infinity();
    if (FileExists(checkpoint_json)) {
      DMASK_ASSIGN_OR_RETURN(const std::string text, ReadFile(checkpoint_json, 1 << 24));
      const nlohmann::json saved = nlohmann::json::parse(text, nullptr, false);
      if (!saved.is_object() || saved.value("run", nlohmann::json()) != run) {
        return absl::FailedPreconditionError(
            absl::StrCat(checkpoint_json, " is a checkpoint of a run with other options",
                         "; use another --out or remove it"));
      }
      try {
        summary.train_loss = saved.at("train_loss").get<std::vector<double>>();
        summary.validation_loss = saved.at("validation_loss").get<std::vector<double>>();
      } catch (const nlohmann::json::exception&) {
        summary.train_loss.clear();
      }
      const int done = static_cast<int>(summary.train_loss.size());
      if (done == 0 || summary.validation_loss.size() != summary.train_loss.size()) {
        return absl::DataLossError(
            absl::StrCat(checkpoint_json, ": no loss curves of whole epochs in it; remove it"));
      }
      // Its encoder is the best of all `done` epochs: it cannot be the one of fewer.
      if (done > options.epochs) {
        return absl::FailedPreconditionError(
            absl::StrCat(checkpoint_json, " is ", done, " epochs on, past --epochs ",
                         options.epochs, "; use another --out or at least ", done, " epochs"));
      }
      DMASK_RETURN_IF_ERROR(LoadTorch(encoder, checkpoint(done, "encoder"), "a checkpoint"));
      DMASK_RETURN_IF_ERROR(LoadTorch(decoder, checkpoint(done, "decoder"), "a checkpoint"));
      DMASK_RETURN_IF_ERROR(LoadTorch(optimizer, checkpoint(done, "optimizer"), "a checkpoint"));
      best = *std::min_element(summary.validation_loss.begin(), summary.validation_loss.end());
      summary.resumed = true;
    }
    // Each epoch shuffles the previous epoch's order with one generator: a resumed run
    // replays the shuffles of the epochs done, so it draws what an uninterrupted one does.
    std::vector<int64_t> order(train.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int64_t>(i);
    for (size_t done = 0; done < summary.train_loss.size(); ++done) {
      std::shuffle(order.begin(), order.end(), random);
    }
    std::unique_ptr<ProgressBar> progress;
    if (options.progress) {
      progress = std::make_unique<ProgressBar>(absl::StrCat("train ", options.encoder.task),
                                               options.epochs);
      progress->Advance(static_cast<int64_t>(summary.train_loss.size()));
    }
    for (int epoch = static_cast<int>(summary.train_loss.size()); epoch < options.epochs; ++epoch) {
      encoder->train();
      decoder->train();
      std::shuffle(order.begin(), order.end(), random);
      // The mirror draws come from a generator of their own, seeded by the epoch, so the
      // shuffles (and a resumed run's replay of them) are those of a run without them.
      std::mt19937_64 mirror_draws(options.seed * 0x9E3779B97F4A7C15ull +
                                   static_cast<uint64_t>(epoch));
      double epoch_loss = 0;
      for (size_t first = 0; first < order.size(); first += static_cast<size_t>(options.batch)) {
        const size_t n = std::min(order.size() - first, static_cast<size_t>(options.batch));
        const torch::Tensor index =
            torch::from_blob(order.data() + first, {static_cast<int64_t>(n)}, torch::kLong).clone();
        torch::Tensor inputs = Rows(train_data.inputs, index);
        torch::Tensor targets = Rows(train_data.targets, index);
        torch::Tensor masks = Rows(train_data.masks, index);
        if (options.mirror) {
          std::vector<uint8_t> draws(n);
          for (uint8_t& draw : draws) draw = static_cast<uint8_t>(mirror_draws() >> 63);
          const torch::Tensor flip =
              torch::from_blob(draws.data(), {static_cast<int64_t>(n), 1, 1, 1}, torch::kUInt8)
                  .to(torch::kBool);
          inputs = torch::where(flip, inputs.flip({3}), inputs);
          targets = torch::where(flip, MirrorProxyTargets(options.encoder.task, targets), targets);
          if (masks.defined()) masks = torch::where(flip, masks.flip({3}), masks);
        }
        optimizer.zero_grad();
        const torch::Tensor loss = ProxyLoss(decoder->forward(encoder->forward(inputs)), targets,
                                             masks, options.object_weight);
        loss.backward();
        optimizer.step();
        epoch_loss += loss.item<double>() * static_cast<double>(n);
      }
      summary.train_loss.push_back(epoch_loss / static_cast<double>(order.size()));
      summary.validation_loss.push_back(
          Loss(encoder, decoder, validation_data, options.batch, options.object_weight));
      if (summary.validation_loss.back() < best) {
        best = summary.validation_loss.back();
        DMASK_RETURN_IF_ERROR(SaveTorchAtomically(encoder, options.out));
        DMASK_RETURN_IF_ERROR(SaveTorchAtomically(decoder, options.out + ".decoder"));
      }
      // The checkpoint: its archives first, the JSON naming them last, then the previous ones go.
      DMASK_RETURN_IF_ERROR(SaveTorchAtomically(encoder, checkpoint(epoch + 1, "encoder")));
      DMASK_RETURN_IF_ERROR(SaveTorchAtomically(decoder, checkpoint(epoch + 1, "decoder")));
      DMASK_RETURN_IF_ERROR(SaveTorchAtomically(optimizer, checkpoint(epoch + 1, "optimizer")));
      DMASK_RETURN_IF_ERROR(WriteFileAtomically(
          checkpoint_json, nlohmann::json{{"run", run},
                                          {"train_loss", summary.train_loss},
                                          {"validation_loss", summary.validation_loss}}
                                   .dump(2) +
                               "\n"));
      for (const char* what : {"encoder", "decoder", "optimizer"}) {
        std::remove(checkpoint(epoch, what).c_str());
      }
      if (progress) progress->Advance();
    }
    nlohmann::json config = TrainedWithJson(options);
    config["train_loss"] = summary.train_loss;
    config["validation_loss"] = summary.validation_loss;
    DMASK_RETURN_IF_ERROR(WriteFileAtomically(options.out + ".json", config.dump(2) + "\n"));
  } catch (const c10::Error& error) {
    return absl::InternalError(absl::StrCat("training failed: ", error.what_without_backtrace()));
  }
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace dmask
