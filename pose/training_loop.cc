#include "pose/training_loop.h"

#include <torch/serialize.h>

#include <cmath>
#include <cstdio>
#include <memory>

#include "absl/strings/str_cat.h"
#include "midlevel/torch_file.h"
#include "util/file.h"
#include "util/hash.h"
#include "util/progress.h"
#include "util/status.h"

namespace dmask {
namespace {

std::vector<PoseEpoch> EpochsFromJson(const nlohmann::json& json) {
  std::vector<PoseEpoch> epochs;
  for (const auto& e : json) {
    epochs.push_back({e.value("train_loss", 0.0), e.value("validation_azimuth", 0.0),
                      e.value("validation_elevation", 0.0)});
  }
  return epochs;
}

}  // namespace

nlohmann::json EpochsJson(const std::vector<PoseEpoch>& epochs) {
  nlohmann::json json = nlohmann::json::array();
  for (const PoseEpoch& e : epochs) {
    json.push_back({{"train_loss", e.train_loss},
                    {"validation_azimuth", e.validation_azimuth},
                    {"validation_elevation", e.validation_elevation}});
  }
  return json;
}

double SeededDraw(const std::string& image, uint64_t seed, uint64_t salt) {
  const uint64_t hash = Checksum64(image.data(), image.size()) ^ (seed * 0x9E3779B97F4A7C15ull) ^
                        (salt * 0xC2B2AE3D27D4EB4Full);
  return static_cast<double>(Checksum64(&hash, sizeof(hash))) / 18446744073709551616.0;
}

namespace internal {

void SplitForTraining(const std::vector<std::string>& images, uint64_t seed, double validation,
                      double fraction, std::vector<int64_t>* train_rows,
                      std::vector<int64_t>* validation_rows) {
  for (size_t i = 0; i < images.size(); ++i) {
    if (SeededDraw(images[i], seed, 1) < validation) {
      validation_rows->push_back(static_cast<int64_t>(i));
    } else if (SeededDraw(images[i], seed, 2) < fraction) {
      train_rows->push_back(static_cast<int64_t>(i));
    }
  }
}

absl::Status WriteModelJson(const std::string& path, nlohmann::json model,
                            const PoseTrainingSummary& summary) {
  model["epochs"] = EpochsJson(summary.epochs);
  model["best_epoch"] = summary.best_epoch;
  model["train_samples"] = summary.train_samples;
  model["validation_samples"] = summary.validation_samples;
  model["stopped_early"] = summary.stopped_early;
  return WriteFileAtomically(path, model.dump(2) + "\n");
}

absl::StatusOr<nlohmann::json> ReadJsonObject(const std::string& path) {
  DMASK_ASSIGN_OR_RETURN(const std::string text, ReadFile(path, 1 << 24));
  nlohmann::json json = nlohmann::json::parse(text, nullptr, false);
  if (json.is_discarded() || !json.is_object()) {
    return absl::DataLossError(absl::StrCat(path, " is not a JSON object"));
  }
  return json;
}

absl::Status RunEpochLoop(
    const EpochLoopOptions& options, const std::shared_ptr<torch::nn::Module>& net,
    torch::optim::Adam& optimizer,
    const std::function<absl::StatusOr<double>(std::mt19937_64& random)>& train_epoch,
    const std::function<absl::StatusOr<PoseEpoch>()>& validate, PoseTrainingSummary* summary) {
  const std::string stem = absl::StrCat(options.out, "/", options.name);
  const std::string checkpoint_json = stem + ".checkpoint.json";
  const auto checkpoint = [&](int epoch, const char* what) {
    return absl::StrCat(stem, ".", what, "-", epoch);
  };
  double best = -1;
  int stale = 0;
  if (FileExists(checkpoint_json)) {
    DMASK_ASSIGN_OR_RETURN(const nlohmann::json saved, ReadJsonObject(checkpoint_json));
    if (saved.value("run", nlohmann::json()) != options.run) {
      return absl::FailedPreconditionError(
          absl::StrCat(options.out, " holds a ", options.name, " run with other options (",
                       checkpoint_json, "); use another --out or remove the folder"));
    }
    summary->epochs = EpochsFromJson(saved.value("epochs", nlohmann::json::array()));
    const int done = static_cast<int>(summary->epochs.size());
    DMASK_RETURN_IF_ERROR(LoadTorch(net, checkpoint(done, "weights"), "a checkpoint"));
    DMASK_RETURN_IF_ERROR(LoadTorch(optimizer, checkpoint(done, "optimizer"), "a checkpoint"));
    summary->best_epoch = saved.value("best_epoch", 0);
    best = saved.value("best", -1.0);
    stale = saved.value("stale", 0);
    summary->stopped_early = saved.value("stopped_early", false);
    summary->resumed = true;
  }
  std::unique_ptr<ProgressBar> progress;
  if (options.progress) progress = std::make_unique<ProgressBar>(options.label, options.epochs);
  if (progress) progress->Advance(static_cast<int64_t>(summary->epochs.size()));
  for (int epoch = static_cast<int>(summary->epochs.size());
       epoch < options.epochs && !summary->stopped_early; ++epoch) {
    // Per-epoch seeds: a resumed run draws what an uninterrupted one does.
    torch::manual_seed(options.seed * 1000003 + static_cast<uint64_t>(epoch));
    std::mt19937_64 random(options.seed * 7919 + static_cast<uint64_t>(epoch));
    const double rate =
        options.learning_rate * std::pow(options.decay, epoch / options.decay_every);
    for (auto& group : optimizer.param_groups()) {
      static_cast<torch::optim::AdamOptions&>(group.options()).lr(rate);
    }
    net->train();
    DMASK_ASSIGN_OR_RETURN(const double loss, train_epoch(random));
    net->eval();
    DMASK_ASSIGN_OR_RETURN(PoseEpoch scores, validate());
    scores.train_loss = loss;
    summary->epochs.push_back(scores);
    const double score = (scores.validation_azimuth + scores.validation_elevation) / 2;
    if (score > best) {
      best = score;
      summary->best_epoch = epoch + 1;
      stale = 0;
      DMASK_RETURN_IF_ERROR(SaveTorchAtomically(net, stem + ".pt"));
    } else if (++stale >= options.patience) {
      summary->stopped_early = true;
    }
    DMASK_RETURN_IF_ERROR(SaveTorchAtomically(net, checkpoint(epoch + 1, "weights")));
    DMASK_RETURN_IF_ERROR(SaveTorchAtomically(optimizer, checkpoint(epoch + 1, "optimizer")));
    DMASK_RETURN_IF_ERROR(WriteFileAtomically(
        checkpoint_json, nlohmann::json{{"run", options.run},
                                        {"epochs", EpochsJson(summary->epochs)},
                                        {"best_epoch", summary->best_epoch},
                                        {"best", best},
                                        {"stale", stale},
                                        {"stopped_early", summary->stopped_early}}
                             .dump(2)));
    std::remove(checkpoint(epoch, "weights").c_str());
    std::remove(checkpoint(epoch, "optimizer").c_str());
    if (progress) progress->Advance();
  }
  return absl::OkStatus();
}

}  // namespace internal
}  // namespace dmask
