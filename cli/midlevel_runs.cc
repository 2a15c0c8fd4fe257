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
#include "midlevel/encoder_training.h"
#include "midlevel/proxy_eval.h"
#include "util/args.h"
#include "util/status.h"

namespace dmask {
namespace {

absl::Status RunFeatures(const Args&, FeaturesState& state) {
  FeatureComputeOptions options = state.options;
  for (const std::string& flag : state.encoders) {
    absl::StatusOr<EncoderSpec> spec = ParseEncoderFlag(flag);
    if (!spec.ok()) return UsageError(spec.status().message());
    spec->input_size = state.input_size;
    options.encoders.push_back(*std::move(spec));
  }
  DMASK_RETURN_IF_ERROR(CheckedOptions(options));
  DMASK_ASSIGN_OR_RETURN(const FeatureComputeSummary summary,
                         ComputeFeatures(state.dataset, options, state.out));
  if (state.json) {
    PrintJson({{"out", state.out},
               {"images", summary.images},
               {"skipped_missing", summary.skipped_missing},
               {"channels", summary.channels},
               {"seconds", summary.seconds}});
  } else {
    std::cout << "wrote " << summary.images << " feature records (" << summary.channels
              << "x16x16) to " << state.out << " in " << absl::StrFormat("%.1f", summary.seconds)
              << " s";
    if (summary.skipped_missing > 0) {
      std::cout << "; left out " << summary.skipped_missing << " samples whose files are missing";
    }
    std::cout << "\n";
  }
  return absl::OkStatus();
}

absl::Status RunTrainMidlevel(const Args&, TrainMidlevelState& state) {
  const MidlevelTrainingOptions& options = state.options;
  DMASK_RETURN_IF_ERROR(CheckedOptions(options));
  DMASK_ASSIGN_OR_RETURN(const MidlevelTrainingSummary summary, TrainMidlevelEncoder(options));
  if (state.json) {
    PrintJson({{"out", options.out},
               {"task", options.encoder.task},
               {"train_images", summary.train_images},
               {"validation_images", summary.validation_images},
               {"train_loss", summary.train_loss},
               {"validation_loss", summary.validation_loss},
               {"resumed", summary.resumed},
               {"seconds", summary.seconds}});
  } else {
    std::cout << options.encoder.task << " encoder: " << options.out << " (" << summary.train_images
              << " train, " << summary.validation_images << " validation images, "
              << absl::StrFormat("%.0f", summary.seconds) << " s"
              << (summary.resumed ? ", resumed" : "") << ")\n";
    for (size_t e = 0; e < summary.train_loss.size(); ++e) {
      std::cout << absl::StrFormat("  epoch %2d  train L1 %.4f  validation L1 %.4f\n", e + 1,
                                   summary.train_loss[e], summary.validation_loss[e]);
    }
  }
  return absl::OkStatus();
}

absl::Status RunEvalMidlevel(const Args&, EvalMidlevelState& state) {
  const ProxyEvalOptions& options = state.options;
  DMASK_RETURN_IF_ERROR(CheckedOptions(options));
  DMASK_ASSIGN_OR_RETURN(const ProxyEvalReport report, EvaluateProxyTask(options));
  if (!state.sheet.empty() && !report.sheet.empty()) {
    DMASK_RETURN_IF_ERROR(WriteImage(state.sheet, report.sheet));
  }
  if (!state.curves.empty()) {
    DMASK_ASSIGN_OR_RETURN(const cv::Mat3b curves, PlotTrainingCurves(options.encoder));
    DMASK_RETURN_IF_ERROR(WriteImage(state.curves, curves));
  }
  if (state.json) {
    PrintJson(ProxyEvalToJson(report));
  } else {
    std::cout << ProxyEvalToText(report);
  }
  return absl::OkStatus();
}

}  // namespace

std::vector<NamedRun> MidlevelRuns() {
  return {{"features", BoundRun(BindFeatures, RunFeatures)},
          {"train-midlevel", BoundRun(BindTrainMidlevel, RunTrainMidlevel)},
          {"eval-midlevel", BoundRun(BindEvalMidlevel, RunEvalMidlevel)}};
}

}  // namespace dmask
