#include "posenet/training_loop.h"

#include <torch/serialize.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <random>

#include "absl/strings/str_cat.h"
#include "midlevel/torch_file.h"
#include "posenet/model_files.h"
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

nlohmann::json ScheduleJson(const PoseSchedule& schedule) {
  return {{"batch", schedule.batch},
          {"learning_rate", schedule.learning_rate},
          {"decay_every", schedule.decay_every},
          {"decay", schedule.decay},
          {"patience", schedule.patience},
          {"seed", schedule.seed}};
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

absl::Status RunEpochLoop(const EpochLoopOptions& options,
                          const std::shared_ptr<torch::nn::Module>& net,
                          torch::optim::Adam& optimizer, int64_t examples,
                          const std::function<torch::Tensor(const torch::Tensor& rows)>& batch_loss,
                          const std::function<absl::StatusOr<PoseEpoch>()>& validate,
                          PoseTrainingSummary* summary) {
  const PoseSchedule& schedule = options.schedule;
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
  std::vector<int64_t> order(static_cast<size_t>(examples));
  std::unique_ptr<ProgressBar> progress;
  if (schedule.progress) progress = std::make_unique<ProgressBar>(options.label, schedule.epochs);
  if (progress) progress->Advance(static_cast<int64_t>(summary->epochs.size()));
  for (int epoch = static_cast<int>(summary->epochs.size());
       epoch < schedule.epochs && !summary->stopped_early; ++epoch) {
    // Per-epoch seeds: a resumed run draws what an uninterrupted one does.
    torch::manual_seed(schedule.seed * 1000003 + static_cast<uint64_t>(epoch));
    std::mt19937_64 random(schedule.seed * 7919 + static_cast<uint64_t>(epoch));
    const double rate =
        schedule.learning_rate * std::pow(schedule.decay, epoch / schedule.decay_every);
    for (auto& group : optimizer.param_groups()) {
      static_cast<torch::optim::AdamOptions&>(group.options()).lr(rate);
    }
    net->train();
    for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int64_t>(i);
    std::shuffle(order.begin(), order.end(), random);
    double loss_sum = 0;
    int64_t seen = 0;
    for (size_t first = 0; first < order.size(); first += static_cast<size_t>(schedule.batch)) {
      const size_t n = std::min(order.size() - first, static_cast<size_t>(schedule.batch));
      if (n < 2) break;  // batch norm needs two samples
      const torch::Tensor rows =
          torch::from_blob(order.data() + first, {static_cast<int64_t>(n)}, torch::kLong).clone();
      const torch::Tensor loss = batch_loss(rows);
      optimizer.zero_grad();
      loss.backward();
      optimizer.step();
      loss_sum += loss.item<double>() * static_cast<double>(n);
      seen += static_cast<int64_t>(n);
    }
    net->eval();
    DMASK_ASSIGN_OR_RETURN(PoseEpoch scores, validate());
    scores.train_loss = loss_sum / static_cast<double>(std::max<int64_t>(seen, 1));
    summary->epochs.push_back(scores);
    const double score = (scores.validation_azimuth + scores.validation_elevation) / 2;
    if (score > best) {
      best = score;
      summary->best_epoch = epoch + 1;
      stale = 0;
      DMASK_RETURN_IF_ERROR(SaveTorchAtomically(net, stem + ".pt"));
    } else if (++stale >= schedule.patience) {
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
