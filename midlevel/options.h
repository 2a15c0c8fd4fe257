#pragma once

// What the mid-level encoders are loaded, trained, run and measured with:
// an encoder's file, dmask's own encoders' config, and the options of
// `dmask features`, `dmask train-midlevel` and `dmask eval-midlevel`. No
// libtorch here (nor in what this includes): dmask binds these fields to its
// flags and checks them without loading it (cli/network.h), dmask-net then
// runs them. Plain values; Check() says whether a value set is usable,
// naming the field.

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "midlevel/object_crop.h"

namespace dmask {

// One frozen encoder (midlevel/feature_extractor.h).
struct EncoderSpec {
  std::string task;  // "normal", "reshading", ... (names the encoder in errors)
  std::string path;  // the module file
  // S the module expects; 0: the encoder's own (an own encoder's config,
  // kTaskonomyInputSize for TorchScript modules).
  int input_size = 0;

  static constexpr int kMinInputSize = 16, kMaxInputSize = 1024;

  absl::Status Check() const;
};

// Parses "--encoder TASK=PATH".
absl::StatusOr<EncoderSpec> ParseEncoderFlag(const std::string& flag);

// dmask's own encoders (midlevel/own_encoder.h).
struct OwnEncoderConfig {
  std::string task = "normal";  // one of ProxyTasks()
  // S, a power of two ≥ 32; 64 by measurement on 2 CPU cores (bench/RESULTS.md,
  // "Mid-level encoders"): better held-out normals than 128 at equal epochs,
  // at a third of the training time.
  int input_size = 64;
  int width = 32;  // channels of the first layer; doubled at each stride
  // Residual blocks at the 16×16 feature resolution, dilated 2, 4, 8, 8, …,
  // so that a feature cell sees the whole crop, not only its neighbourhood.
  // Chosen per task by measurement (scripts/train_encoders.sh; bench/RESULTS.md,
  // "Encoders that carry pose"): 2 for normals, none for re-shading.
  int blocks = 0;

  static constexpr int kMinInputSize = 32, kMaxInputSize = 512;
  static constexpr int kMinWidth = 4, kMaxWidth = 256;
  static constexpr int kMaxBlocks = 16;

  absl::Status Check() const;
  int target_channels() const;  // of the task's target image
};

// `dmask features` (midlevel/compute_features.h).
struct FeatureComputeOptions {
  std::vector<EncoderSpec> encoders;           // each cropped at its own input size
  double margin = ObjectCropOptions().margin;  // crop side over the box's larger side
  std::string annotations;                     // default: ROOT/pix3d.json; or a split file
  int batch = 16;                              // crops per encoder call
  bool skip_missing = false;  // leave out (and count) samples whose files are missing
  bool progress = true;       // a progress bar when stderr is a terminal
  // Each crop mirrored left-right before the encoders: the second view of
  // test-time mirroring (AverageMirrored, posenet/stage1.h).
  bool mirror = false;

  static constexpr int kMaxBatch = 1024;

  absl::Status Check() const;
};

// `dmask train-midlevel` (midlevel/encoder_training.h).
struct MidlevelTrainingOptions {
  OwnEncoderConfig encoder;
  std::string dataset;      // a synthetic dataset root (made by dmask synth)
  std::string annotations;  // default: DATASET/pix3d.json; or a split file
  std::string out;          // the encoder archive; OUT.json is written beside it
  int epochs = 10;
  int batch = 16;
  double learning_rate = 1e-3;
  double validation = 0.1;  // share of images held out for the validation loss
  // The loss is L1 over the crop plus object_weight × L1 over the object's
  // pixels (its visible mask), to spend the encoder on the object rather than
  // the room; 0: the crop alone.
  double object_weight = 0;
  // Mirror augmentation: each training crop of a batch is, by a draw from
  // the seed and the epoch, mirrored left-right with its target (a normal's
  // x component negated: MirrorProxyTargets, midlevel/encoder_training.h), half
  // the time. Validation reads the crops as they are.
  bool mirror = false;
  uint64_t seed = 1;
  int threads = 0;  // 0: all cores
  bool progress = true;

  static constexpr int kMaxEpochs = 1000;
  static constexpr double kMaxObjectWeight = 100;
  static constexpr int kMaxBatch = 1024;

  absl::Status Check() const;
};

// `dmask eval-midlevel` (midlevel/proxy_eval.h).
struct ProxyEvalOptions {
  std::string encoder;      // PATH of an own encoder (PATH.json, PATH.decoder beside it)
  std::string dataset;      // a synthetic dataset root
  std::string annotations;  // default: DATASET/pix3d.json; or a split file
  int eval_size = 128;      // side at which predictions meet targets
  int64_t limit = 0;        // the first N images only (0: all)
  int pictures = 6;         // images in the sheet, spread over the dataset
  int batch = 32;
  int threads = 0;  // 0: all cores
  bool progress = true;

  static constexpr int kMinEvalSize = 16, kMaxEvalSize = 1024;
  static constexpr int kMaxPictures = 64;
  static constexpr int kMaxBatch = 1024;

  absl::Status Check() const;
};

}  // namespace dmask
