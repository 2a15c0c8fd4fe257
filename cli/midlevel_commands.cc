// dmask features, train-midlevel, eval-midlevel: the mid-level encoders and
// their features (run by dmask-net, cli/midlevel_runs.cc).

#include <string>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "cli/commands.h"
#include "cli/network.h"
#include "midlevel/proxy_tasks.h"

namespace dmask {

void BindFeatures(Flags* flags, FeaturesState* state) {
  FeatureComputeOptions& options = state->options;
  flags->String("dataset", &state->dataset, "DIR", "the dataset (a Pix3D root)")
      .Required()
      .Repeated("encoder", &state->encoders, "TASK=PATH",
                "an encoder and the task it names (repeatable; the channels come in this order)")
      .Required()
      .String("out", &state->out, "FILE", "the feature file")
      .Required()
      .String("annotations", &options.annotations, "FILE", "a split file instead of DIR/pix3d.json")
      .Int("input-size", &state->input_size, EncoderSpec::kMinInputSize, EncoderSpec::kMaxInputSize,
           "the encoders' input side")
      .Metavar("S")
      .Default("each encoder's own: an own encoder's config, 256 for TorchScript modules")
      .Double("margin", &options.margin, 1, 4, "crop side over the box's larger side")
      .Metavar("M")
      .Int("batch", &options.batch, 1, FeatureComputeOptions::kMaxBatch, "crops per encoder call")
      .Switch("skip-missing", &options.skip_missing,
              "leave out (and count) the samples whose image, mask or model file is missing, "
              "instead of failing")
      .Switch("mirror", &options.mirror,
              "mirror each crop left-right before the encoders: the second view of test-time "
              "mirroring (dmask eval --mirror-features)")
      .Switch("json", &state->json, "print the summary as JSON");
}

void BindTrainMidlevel(Flags* flags, TrainMidlevelState* state) {
  MidlevelTrainingOptions& options = state->options;
  flags
      ->String("task", &options.encoder.task, "T",
               absl::StrCat("the proxy task: ", absl::StrJoin(ProxyTasks(), ", ")))
      .Required()
      .Default("")
      .String("dataset", &options.dataset, "DIR", "a synthetic dataset (dmask synth)")
      .Required()
      .String("out", &options.out, "PATH", "the encoder; PATH.decoder and PATH.json beside it")
      .Required()
      .String("annotations", &options.annotations, "FILE", "a split file instead of DIR/pix3d.json")
      .Int("input-size", &options.encoder.input_size, OwnEncoderConfig::kMinInputSize,
           OwnEncoderConfig::kMaxInputSize, "crop side, a power of two")
      .Metavar("S")
      .Int("width", &options.encoder.width, OwnEncoderConfig::kMinWidth,
           OwnEncoderConfig::kMaxWidth, "first layer's channels, doubled at each stride")
      .Metavar("W")
      .Int("blocks", &options.encoder.blocks, 0, OwnEncoderConfig::kMaxBlocks,
           "dilated residual blocks at the 16 x 16 feature resolution (a wider view per cell)")
      .Metavar("B")
      .Int("epochs", &options.epochs, 1, MidlevelTrainingOptions::kMaxEpochs,
           "passes over the images")
      .Int("batch", &options.batch, 1, MidlevelTrainingOptions::kMaxBatch, "crops per step")
      .Double("object-weight", &options.object_weight, 0, MidlevelTrainingOptions::kMaxObjectWeight,
              "extra weight of the object's pixels (its visible mask) in the L1 loss")
      .Metavar("W")
      .Switch("mirror", &options.mirror,
              "mirror augmentation: each training crop mirrored left-right, with its target, half "
              "the time");
  BindLearningRate(flags, &options.learning_rate, "Adam's learning rate");
  BindSeed(flags, &options.seed, "the seed of the validation part, the weights and the shuffles");
  BindJobs(flags, &options.threads, "threads");
  flags->Switch("json", &state->json, "print the summary as JSON");
}

void BindEvalMidlevel(Flags* flags, EvalMidlevelState* state) {
  ProxyEvalOptions& options = state->options;
  flags
      ->String("encoder", &options.encoder, "PATH",
               "one of dmask's own encoders (PATH.json and PATH.decoder beside it)")
      .Required()
      .String("dataset", &options.dataset, "DIR", "a synthetic dataset it was not trained on")
      .Required()
      .String("annotations", &options.annotations, "FILE", "a split file instead of DIR/pix3d.json")
      .Int("eval-size", &options.eval_size, ProxyEvalOptions::kMinEvalSize,
           ProxyEvalOptions::kMaxEvalSize, "comparison side")
      .Metavar("E")
      .Int64("limit", &options.limit, 0, 100'000'000, "the first N images only")
      .Default("all")
      .String("sheet", &state->sheet, "PNG", "input | prediction | target for --pictures images")
      .Int("pictures", &options.pictures, 0, ProxyEvalOptions::kMaxPictures,
           "images in the sheet, spread over the dataset")
      .String("curves", &state->curves, "PNG", "the training's loss curves (from PATH.json)");
  BindJobs(flags, &options.threads, "threads");
  flags->Switch("json", &state->json, "print the report as JSON");
}

std::vector<NamedCommand> MidlevelCommands() {
  return {
      {"features",
       BoundCommand<FeaturesState>(
           "dmask features --dataset DIR --encoder TASK=PATH [--encoder TASK=PATH ...] --out FILE",
           "Computes the frozen mid-level features of every image of a dataset (a Pix3D root)\n"
           "once: each image cropped square around its object's box, resized, RGB in [-1, 1], "
           "run\n"
           "through each encoder (TorchScript or dmask's own; float N x 8 x 16 x 16, checked at\n"
           "load); the encoders' channels are concatenated in the order given (normal, "
           "reshading:\n"
           "the paper's 16 x 16 x 16). One checksummed, random-access file "
           "(docs/midlevel.md).\n",
           BindFeatures, nullptr)},
      {"train-midlevel",
       BoundCommand<TrainMidlevelState>(
           "dmask train-midlevel --task T --dataset DIR --out PATH [--epochs N]",
           "Trains one of dmask's own mid-level encoders on a synthetic dataset's proxy targets\n"
           "(no pose labels): an encoder RGB crop -> 8 x 16 x 16 with a decoder to the task's\n"
           "image, L1 loss, Adam; keeps the encoder of the epoch with the lowest validation "
           "loss\n"
           "(a seeded 10 % of the images). Tasks: normal, reshading, depth, edges (occlusion),\n"
           "autoencoding. Writes PATH and PATH.decoder (libtorch archives) and PATH.json "
           "(config\n"
           "and loss curves); `dmask features --encoder TASK=PATH` loads it, `dmask\n"
           "eval-midlevel` measures it. Deterministic for a seed and --jobs. Checkpoints every\n"
           "epoch: rerun the same command to resume, with more --epochs to go on "
           "(docs/midlevel.md).\n",
           BindTrainMidlevel, nullptr)},
      {"eval-midlevel",
       BoundCommand<EvalMidlevelState>(
           "dmask eval-midlevel --encoder PATH --dataset DIR [--sheet PNG] [--curves PNG] "
           "[--json]",
           "Measures one of dmask's own encoders (with the decoder trained beside it) on its "
           "proxy\n"
           "task on a dataset it was not trained on: L1 over the crop and over the object; for\n"
           "normals the angular error (mean, median, share under 11.25 / 22.5 / 30 degrees).\n"
           "Predictions are resized to --eval-size and compared with targets cropped at that "
           "size,\n"
           "so encoders of any input size compare alike (docs/midlevel.md).\n",
           BindEvalMidlevel, nullptr)},
  };
}

}  // namespace dmask
