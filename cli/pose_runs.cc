// dmask train and eval: the pose networks' training and evaluation (dmask-net).

#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "cli/commands.h"
#include "cli/network.h"
#include "codec/image_io.h"
#include "plot/confusion_plot.h"
#include "posenet/evaluate.h"
#include "posenet/stage1.h"
#include "posenet/stage2.h"
#include "util/args.h"
#include "util/file.h"
#include "util/parallel.h"
#include "util/status.h"

namespace dmask {
namespace {

void PrintTrainingSummary(const Args& args, int stage, const std::string& what,
                          const std::string& out, const PoseTrainingSummary& summary) {
  if (args.Has("json")) {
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

// --epochs, --batch, --learning-rate, --seed and --jobs of `dmask train`.
absl::Status ParseSchedule(const Args& args, PoseSchedule* schedule) {
  DMASK_ASSIGN_OR_RETURN(schedule->epochs, args.GetInt("epochs", schedule->epochs, 1, 1000));
  DMASK_ASSIGN_OR_RETURN(schedule->batch, args.GetInt("batch", schedule->batch, 2, 4096));
  DMASK_ASSIGN_OR_RETURN(schedule->learning_rate,
                         args.GetDouble("learning-rate", schedule->learning_rate, 1e-7, 0.5));
  DMASK_ASSIGN_OR_RETURN(const int seed, args.GetInt("seed", 1, 0, 2147483647));
  schedule->seed = static_cast<uint64_t>(seed);
  DMASK_ASSIGN_OR_RETURN(schedule->threads, args.GetInt("jobs", 0, 0, 1024));
  return absl::OkStatus();
}

absl::Status RunTrainStage2(const Args& args) {
  DMASK_RETURN_IF_ERROR(NeedOption(args, "cache"));
  for (const char* name : {"channels", "azimuth-bins", "elevation-bins", "fraction", "input"}) {
    if (args.Has(name)) {
      return UsageError(absl::StrCat("--", name, " is stage 1's; stage 2 takes it from there"));
    }
  }
  Stage2TrainingOptions options;
  options.dataset = args.Get("dataset");
  options.annotations = args.Get("annotations", "");
  options.features = args.Get("features");
  options.cache = args.Get("cache");
  options.model = args.Get("out");
  options.variant = args.Get("variant", options.variant);
  DMASK_ASSIGN_OR_RETURN(options.candidates, args.GetInt("candidates", options.candidates, 2, 16));
  DMASK_RETURN_IF_ERROR(ParseSchedule(args, &options.schedule));
  if (absl::Status status = options.Check(); !status.ok()) return UsageError(status.message());
  DMASK_ASSIGN_OR_RETURN(const PoseTrainingSummary summary, TrainStage2(options));
  PrintTrainingSummary(args, 2, options.variant, options.model, summary);
  return absl::OkStatus();
}

absl::Status RunTrain(const Args& args) {
  DMASK_RETURN_IF_ERROR(NeedOption(args, "stage"));
  for (const char* name : {"dataset", "out"}) DMASK_RETURN_IF_ERROR(NeedOption(args, name));
  const std::string input = args.Get("input", "features");
  if (input == "features" || args.Get("stage") == "2") {
    DMASK_RETURN_IF_ERROR(NeedOption(args, "features"));
  }
  if (args.Get("stage") == "2") return RunTrainStage2(args);
  if (args.Get("stage") != "1") {
    return UsageError(absl::StrCat("--stage must be 1 or 2, got '", args.Get("stage"), "'"));
  }
  for (const char* name : {"cache", "candidates"}) {
    if (args.Has(name)) return UsageError(absl::StrCat("--", name, " is for --stage 2"));
  }
  Stage1TrainingOptions options;
  options.dataset = args.Get("dataset");
  options.annotations = args.Get("annotations", "");
  options.features = args.Get("features", "");
  options.out = args.Get("out");
  options.net.variant = args.Get("variant", options.net.variant);
  options.net.input = input;
  DMASK_ASSIGN_OR_RETURN(
      options.net.input_channels,
      args.GetInt("channels", input == "rgb" ? 3 : options.net.input_channels, 1, 256));
  DMASK_RETURN_IF_ERROR(ReadGridBins(args, &options.net.grid));
  DMASK_ASSIGN_OR_RETURN(options.fraction, args.GetDouble("fraction", options.fraction, 1e-4, 1));
  DMASK_RETURN_IF_ERROR(ParseSchedule(args, &options.schedule));
  if (absl::Status status = options.Check(); !status.ok()) return UsageError(status.message());
  DMASK_ASSIGN_OR_RETURN(const PoseTrainingSummary summary, TrainStage1(options));
  PrintTrainingSummary(args, 1, options.net.variant, options.out, summary);
  return absl::OkStatus();
}

absl::Status RunEval(const Args& args) {
  PoseEvalOptions options;
  options.dataset = args.Get("dataset", "");
  options.annotations = args.Get("annotations", "");
  options.features = args.Get("features", "");
  options.model = args.Get("model", DMASK_MODELS_DIR "/pose");
  options.cache = args.Get("cache", "");
  options.cad = args.Get("cad", options.cad);
  options.refine = args.Has("refine");
  if (options.refine && options.cache.empty()) return UsageError("--refine needs --cache FILE");
  DMASK_ASSIGN_OR_RETURN(options.threads, args.GetInt("jobs", 0, 0, 1024));
  if (absl::Status status = options.Check(); !status.ok()) return UsageError(status.message());
  DMASK_ASSIGN_OR_RETURN(const PoseEvaluation evaluation, EvaluatePose(options));
  if (args.Has("confusion")) {
    DMASK_RETURN_IF_ERROR(MakeDirectories(args.Get("confusion")));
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
      const std::string stem = absl::StrCat(args.Get("confusion"), "/", section.name);
      DMASK_RETURN_IF_ERROR(
          WriteImage(stem + "_azimuth.png", ConfusionPlot(section.azimuth_confusion, azimuth)));
      DMASK_RETURN_IF_ERROR(WriteImage(stem + "_elevation.png",
                                       ConfusionPlot(section.elevation_confusion, elevation)));
    }
  }
  if (args.Has("json")) {
    nlohmann::json json = PoseEvaluationToJson(evaluation);
    json["model"] = options.model;
    PrintJson(json);
  } else {
    std::cout << PoseEvaluationToMarkdown(evaluation);
  }
  return absl::OkStatus();
}

}  // namespace

std::vector<NamedRun> PoseRuns() { return {{"train", RunTrain}, {"eval", RunEval}}; }

}  // namespace dmask
