// dmask train and eval: the pose networks' training and evaluation (dmask-net).

#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "cli/commands.h"
#include "cli/network.h"
#include "codec/image_io.h"
#include "plot/confusion_plot.h"
#include "posenet/evaluate.h"
#include "posenet/training.h"
#include "util/args.h"
#include "util/file.h"
#include "util/status.h"

namespace dmask {
namespace {

void PrintTrainingSummary(bool json, int stage, const std::string& what, const std::string& out,
                          const PoseTrainingSummary& summary) {
  if (json) {
    PrintJson({{"out", out},
               {"stage", stage},
               {"train_samples", summary.train_samples},
               {"validation_samples", summary.validation_samples},
               {"epochs", EpochsJson(summary.epochs)},
               {"best_epoch", summary.best_epoch},
               {"stopped_early", summary.stopped_early},
               {"resumed", summary.resumed},
               {"seconds", summary.seconds}});
    return;
  }
  std::cout << "stage " << stage << " (" << what << "): " << out << " (" << summary.train_samples
            << " train, " << summary.validation_samples << " validation samples, "
            << absl::StrFormat("%.0f", summary.seconds) << " s"
            << (summary.resumed ? ", resumed" : "") << ")\n";
  for (size_t e = 0; e < summary.epochs.size(); ++e) {
    std::cout << absl::StrFormat(
        "  epoch %2d  train loss %.4f  validation azimuth %.1f %%  elevation %.1f %%%s\n", e + 1,
        summary.epochs[e].train_loss, 100 * summary.epochs[e].validation_azimuth,
        100 * summary.epochs[e].validation_elevation,
        static_cast<int>(e + 1) == summary.best_epoch ? "  (kept)" : "");
  }
}

absl::Status RunTrainStage2(const Args& args, const TrainState& state) {
  for (const char* name : {"channels", "azimuth-bins", "elevation-bins", "fraction", "input",
                           "mask-side", "rgb-blocks"}) {
    if (args.Has(name)) {
      return UsageError(absl::StrCat("--", name, " is stage 1's; stage 2 takes it from there"));
    }
  }
  // Stage 2 trains and answers on the crops alone; mirroring it gained nothing
  // (bench/RESULTS.md, "Stage 2 mirrored").
  for (const char* name : {"mirror", "mirror-features"}) {
    if (args.Has(name)) {
      return UsageError(absl::StrCat("--", name, " is stage 1's; stage 2 reads the crops alone"));
    }
  }
  const Stage1TrainingOptions& stage1 = state.stage1;
  Stage2TrainingOptions options = state.stage2;
  options.dataset = stage1.dataset;
  options.annotations = stage1.annotations;
  options.features = stage1.features;
  options.model = stage1.out;
  options.variant = stage1.net.variant;
  options.schedule = stage1.schedule;
  DMASK_RETURN_IF_ERROR(CheckedOptions(options));
  DMASK_ASSIGN_OR_RETURN(const PoseTrainingSummary summary, TrainStage2(options));
  PrintTrainingSummary(state.json, 2, options.variant, options.model, summary);
  return absl::OkStatus();
}

absl::Status RunTrain(const Args& args, TrainState& state) {
  if (state.stage == 2) return RunTrainStage2(args, state);
  for (const char* name : {"cache", "candidates"}) {
    if (args.Has(name)) return UsageError(absl::StrCat("--", name, " is for --stage 2"));
  }
  Stage1TrainingOptions& options = state.stage1;
  if (options.net.input == "rgb" && !args.Has("channels")) {
    options.net.input_channels = PoseNetConfig::kRgbChannels;
  }
  DMASK_RETURN_IF_ERROR(CheckedOptions(options));
  DMASK_ASSIGN_OR_RETURN(const PoseTrainingSummary summary, TrainStage1(options));
  PrintTrainingSummary(state.json, 1, options.net.variant, options.out, summary);
  return absl::OkStatus();
}

absl::Status RunEval(const Args&, EvalState& state) {
  PoseEvalOptions& options = state.options;
  if (options.model.empty()) options.model = DMASK_MODELS_DIR "/pose";
  DMASK_RETURN_IF_ERROR(CheckedOptions(options));
  DMASK_ASSIGN_OR_RETURN(const PoseEvaluation evaluation, EvaluatePose(options));
  if (!state.confusion.empty()) {
    DMASK_RETURN_IF_ERROR(MakeDirectories(state.confusion));
    ConfusionPlotOptions azimuth, elevation;
    for (int bin = 0; bin < evaluation.grid.azimuth_bins; ++bin) {
      azimuth.labels.push_back(absl::StrFormat("%.0f", evaluation.grid.AzimuthCenter(bin)));
    }
    for (int bin = 0; bin < evaluation.grid.elevation_bins; ++bin) {
      elevation.labels.push_back(absl::StrFormat("%.0f", evaluation.grid.ElevationCenter(bin)));
    }
    for (const PoseEvalSection& section : evaluation.sections) {
      azimuth.title = absl::StrCat(section.name, ": azimuth bin (centre, degrees)");
      elevation.title = absl::StrCat(section.name, ": elevation bin (centre, degrees)");
      const std::string stem = absl::StrCat(state.confusion, "/", section.name);
      DMASK_RETURN_IF_ERROR(
          WriteImage(stem + "_azimuth.png", ConfusionPlot(section.azimuth_confusion, azimuth)));
      DMASK_RETURN_IF_ERROR(WriteImage(stem + "_elevation.png",
                                       ConfusionPlot(section.elevation_confusion, elevation)));
    }
  }
  if (state.json) {
    nlohmann::json json = PoseEvaluationToJson(evaluation);
    json["model"] = options.model;
    PrintJson(json);
  } else {
    std::cout << PoseEvaluationToMarkdown(evaluation);
  }
  return absl::OkStatus();
}

}  // namespace

std::vector<NamedRun> PoseRuns() {
  return {{"train", BoundRun(BindTrain, RunTrain)}, {"eval", BoundRun(BindEval, RunEval)}};
}

}  // namespace dmask
