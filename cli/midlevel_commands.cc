// dmask features, train-midlevel, eval-midlevel: the mid-level encoders and their features.

#include <iostream>
#include <nlohmann/json.hpp>
#include <string>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "cli/commands.h"
#include "midlevel/compute_features.h"
#include "midlevel/own_encoder.h"
#include "midlevel/proxy_eval.h"
#include "renderer/image_io.h"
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

std::vector<NamedCommand> MidlevelCommands() {
  return {
      {"features",
       {"dmask features --dataset DIR --encoder TASK=PATH [--encoder TASK=PATH ...] --out FILE",
        "Computes the frozen mid-level features of every image of a dataset (a Pix3D root)\n"
        "once: each image cropped square around its object's box, resized, RGB in [-1, 1], run\n"
        "through each encoder (TorchScript or dmask's own; float N x 8 x 16 x 16, checked at\n"
        "load); the\n"
        "encoders' channels are concatenated in the order given (normal, reshading: the\n"
        "paper's 16 x 16 x 16). One checksummed, random-access file (docs/midlevel.md).\n"
        "  --annotations FILE   a split file instead of DIR/pix3d.json\n"
        "  --input-size S       the encoders' input side (default: each encoder's own: an own\n"
        "                       encoder's config, 256 for TorchScript modules)\n"
        "  --margin M           crop side over the box's larger side (default " +
            absl::StrCat(FeatureComputeOptions().margin) +
            ")\n"
            "  --batch N            crops per encoder call (default 16)\n"
            "  --skip-missing       leave out (and count) the samples whose image, mask or model\n"
            "                       file is missing, instead of failing\n",
        {"dataset", "encoder", "out", "annotations", "input-size", "margin", "batch"},
        {"json", "skip-missing"},
        RunFeatures}},
      {"train-midlevel",
       {"dmask train-midlevel --task T --dataset DIR --out PATH [--epochs N]",
        "Trains one of dmask's own mid-level encoders on a synthetic dataset's proxy targets\n"
        "(no pose labels): an encoder RGB crop -> 8 x 16 x 16 with a decoder to the task's\n"
        "image, L1 loss, Adam; keeps the encoder of the epoch with the lowest validation loss\n"
        "(a seeded 10 % of the images). Tasks: normal, reshading, depth, edges (occlusion),\n"
        "autoencoding. Writes PATH and PATH.decoder (libtorch archives) and PATH.json (config\n"
        "and loss curves); `dmask features --encoder TASK=PATH` loads it, `dmask\n"
        "eval-midlevel` measures it. Deterministic for a seed and --jobs (docs/midlevel.md).\n"
        "  --annotations FILE   a split file instead of DIR/pix3d.json\n"
        "  --input-size S       crop side, a power of two (default 64)\n"
        "  --width W            first layer's channels, doubled at each stride (default 32)\n"
        "  --epochs N --batch N --learning-rate LR --seed S   (defaults 10, 16, 0.001, 1)\n"
        "  --jobs N             threads (default: all cores)\n",
        {"task", "dataset", "annotations", "out", "input-size", "width", "epochs", "batch",
         "learning-rate", "seed", "jobs"},
        {"json"},
        RunTrainMidlevel}},
      {"eval-midlevel",
       {"dmask eval-midlevel --encoder PATH --dataset DIR [--sheet PNG] [--curves PNG] [--json]",
        "Measures one of dmask's own encoders (with the decoder trained beside it) on its proxy\n"
        "task on a dataset it was not trained on: L1 over the crop and over the object; for\n"
        "normals the angular error (mean, median, share under 11.25 / 22.5 / 30 degrees).\n"
        "Predictions are resized to --eval-size and compared with targets cropped at that size,\n"
        "so encoders of any input size compare alike (docs/midlevel.md).\n"
        "  --annotations FILE   a split file instead of DIR/pix3d.json\n"
        "  --eval-size E        comparison side (default 128)\n"
        "  --limit N            the first N images only\n"
        "  --sheet PNG          input | prediction | target for --pictures images (default 6)\n"
        "  --curves PNG         the training's loss curves (from PATH.json)\n"
        "  --jobs N             threads (default: all cores)\n",
        {"encoder", "dataset", "annotations", "eval-size", "limit", "sheet", "pictures", "curves",
         "jobs"},
        {"json"},
        RunEvalMidlevel}},
  };
}

}  // namespace dmask
