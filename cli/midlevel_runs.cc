// dmask features, train-midlevel, eval-midlevel: the mid-level encoders and their
// features (dmask-net).

#include <iostream>
#include <nlohmann/json.hpp>
#include <string>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "cli/commands.h"
#include "cli/network.h"
#include "codec/image_io.h"
#include "midlevel/compute_features.h"
#include "midlevel/own_encoder.h"
#include "midlevel/proxy_eval.h"
#include "util/args.h"
#include "util/status.h"

namespace dmask {
namespace {

absl::Status RunFeatures(const Args& args) {
  DMASK_RETURN_IF_ERROR(NeedOption(args, "dataset"));
  DMASK_RETURN_IF_ERROR(NeedOption(args, "out"));
  FeatureComputeOptions options;
  for (const std::string& flag : args.GetAll("encoder")) {
    absl::StatusOr<EncoderSpec> spec = ParseEncoderFlag(flag);
    if (!spec.ok()) return UsageError(spec.status().message());
    options.encoders.push_back(*std::move(spec));
  }
  options.annotations = args.Get("annotations", "");
  DMASK_ASSIGN_OR_RETURN(const int input_size, args.GetInt("input-size", 0, 16, 1024));
  for (EncoderSpec& spec : options.encoders) spec.input_size = input_size;
  DMASK_ASSIGN_OR_RETURN(options.margin, args.GetDouble("margin", options.margin, 1, 4));
  DMASK_ASSIGN_OR_RETURN(options.batch, args.GetInt("batch", 16, 1, 1024));
  options.skip_missing = args.Has("skip-missing");
  if (absl::Status status = options.Check(); !status.ok()) return UsageError(status.message());
  DMASK_ASSIGN_OR_RETURN(const FeatureComputeSummary summary,
                         ComputeFeatures(args.Get("dataset"), options, args.Get("out")));
  if (args.Has("json")) {
    PrintJson({{"out", args.Get("out")},
               {"images", summary.images},
               {"skipped_missing", summary.skipped_missing},
               {"channels", summary.channels},
               {"seconds", summary.seconds}});
  } else {
    std::cout << "wrote " << summary.images << " feature records (" << summary.channels
              << "x16x16) to " << args.Get("out") << " in "
              << absl::StrFormat("%.1f", summary.seconds) << " s";
    if (summary.skipped_missing > 0) {
      std::cout << "; left out " << summary.skipped_missing << " samples whose files are missing";
    }
    std::cout << "\n";
  }
  return absl::OkStatus();
}

absl::Status RunTrainMidlevel(const Args& args) {
  DMASK_RETURN_IF_ERROR(NeedOption(args, "task"));
  DMASK_RETURN_IF_ERROR(NeedOption(args, "dataset"));
  DMASK_RETURN_IF_ERROR(NeedOption(args, "out"));
  MidlevelTrainingOptions options;
  options.encoder.task = args.Get("task");
  options.dataset = args.Get("dataset");
  options.annotations = args.Get("annotations", "");
  options.out = args.Get("out");
  DMASK_ASSIGN_OR_RETURN(options.encoder.input_size,
                         args.GetInt("input-size", options.encoder.input_size, 32, 512));
  DMASK_ASSIGN_OR_RETURN(options.encoder.width,
                         args.GetInt("width", options.encoder.width, 4, 256));
  DMASK_ASSIGN_OR_RETURN(options.epochs, args.GetInt("epochs", options.epochs, 1, 1000));
  DMASK_ASSIGN_OR_RETURN(options.batch, args.GetInt("batch", options.batch, 1, 1024));
  DMASK_ASSIGN_OR_RETURN(options.learning_rate,
                         args.GetDouble("learning-rate", options.learning_rate, 1e-7, 0.5));
  DMASK_ASSIGN_OR_RETURN(const int seed, args.GetInt("seed", 1, 0, 2147483647));
  options.seed = static_cast<uint64_t>(seed);
  DMASK_ASSIGN_OR_RETURN(options.threads, args.GetInt("jobs", 0, 0, 1024));
  if (absl::Status status = options.Check(); !status.ok()) return UsageError(status.message());
  DMASK_ASSIGN_OR_RETURN(const MidlevelTrainingSummary summary, TrainMidlevelEncoder(options));
  if (args.Has("json")) {
    PrintJson({{"out", options.out},
               {"task", options.encoder.task},
               {"train_images", summary.train_images},
               {"validation_images", summary.validation_images},
               {"train_loss", summary.train_loss},
               {"validation_loss", summary.validation_loss},
               {"seconds", summary.seconds}});
  } else {
    std::cout << options.encoder.task << " encoder: " << options.out << " (" << summary.train_images
              << " train, " << summary.validation_images << " validation images, "
              << absl::StrFormat("%.0f", summary.seconds) << " s)\n";
    for (size_t e = 0; e < summary.train_loss.size(); ++e) {
      std::cout << absl::StrFormat("  epoch %2d  train L1 %.4f  validation L1 %.4f\n", e + 1,
                                   summary.train_loss[e], summary.validation_loss[e]);
    }
  }
  return absl::OkStatus();
}

absl::Status RunEvalMidlevel(const Args& args) {
  DMASK_RETURN_IF_ERROR(NeedOption(args, "encoder"));
  DMASK_RETURN_IF_ERROR(NeedOption(args, "dataset"));
  ProxyEvalOptions options;
  options.encoder = args.Get("encoder");
  options.dataset = args.Get("dataset");
  options.annotations = args.Get("annotations", "");
  DMASK_ASSIGN_OR_RETURN(options.eval_size, args.GetInt("eval-size", options.eval_size, 16, 1024));
  DMASK_ASSIGN_OR_RETURN(const int limit, args.GetInt("limit", 0, 0, 100000000));
  options.limit = limit;
  DMASK_ASSIGN_OR_RETURN(options.pictures, args.GetInt("pictures", options.pictures, 0, 64));
  DMASK_ASSIGN_OR_RETURN(options.threads, args.GetInt("jobs", 0, 0, 1024));
  if (absl::Status status = options.Check(); !status.ok()) return UsageError(status.message());
  DMASK_ASSIGN_OR_RETURN(const ProxyEvalReport report, EvaluateProxyTask(options));
  if (args.Has("sheet") && !report.sheet.empty()) {
    DMASK_RETURN_IF_ERROR(WriteImage(args.Get("sheet"), report.sheet));
  }
  if (args.Has("curves")) {
    DMASK_ASSIGN_OR_RETURN(const cv::Mat3b curves, PlotTrainingCurves(options.encoder));
    DMASK_RETURN_IF_ERROR(WriteImage(args.Get("curves"), curves));
  }
  if (args.Has("json")) {
    PrintJson(ProxyEvalToJson(report));
  } else {
    std::cout << ProxyEvalToText(report);
  }
  return absl::OkStatus();
}

}  // namespace

std::vector<NamedRun> MidlevelRuns() {
  return {{"features", RunFeatures},
          {"train-midlevel", RunTrainMidlevel},
          {"eval-midlevel", RunEvalMidlevel}};
}

}  // namespace dmask
