#pragma once

// What the pose networks are built, trained and evaluated with: the
// networks' config, the training schedule, the options of `dmask train` and
// `dmask eval`. No libtorch here (nor in what this includes): dmask binds
// these fields to its flags and checks them without loading it
// (cli/network.h), dmask-net then runs them. Plain values; Check() says
// whether a value set is usable, naming the field.

#include <cstdint>
#include <string>

#include "absl/status/status.h"
#include "pose/refine.h"
#include "renderer/camera.h"

namespace dmask {

struct OwnEncoderConfig;  // midlevel/options.h

struct PoseNetConfig {
  std::string variant = "compact";  // "paper" or "compact" (posenet/pose_net.h)
  // "features": frozen feature maps; "rgb": RGB crops (3×64×64) through an
  // encoder of the mid-level architecture trained with the rest from
  // scratch (the paper's Baseline).
  std::string input = "features";
  int input_channels = 16;  // of the feature maps (8 per encoder); 3 for rgb
  GridSpec grid;            // the bins the heads classify (the D-mask grid's)
  double dropout = 0.5;     // before each fully connected layer after the first
  // Stage 1 also reads the object's mask when this is not 0: the mask cropped
  // as the features were, at mask_side × mask_side, its pixels stacked into
  // (mask_side / 16)² channels beside the 16×16 features. 16, 32, 64 or 128.
  // The shipped model's recipe uses 32 (scripts/train_pose.sh; chosen in
  // bench/RESULTS.md, "The object's mask in stage 1").
  int mask_side = 0;
  // With rgb input: the dilated residual blocks of its encoder
  // (OwnEncoderConfig::blocks); 0 is the re-shading encoder's architecture,
  // 2 the normal encoder's. Not 0 only with rgb input.
  int rgb_blocks = 0;

  static constexpr int kMaxInputChannels = 256;
  static constexpr int kRgbChannels = 3;
  // The features' side (kFeatureSide, midlevel/feature_extractor.h, which
  // needs libtorch; pose_net.cc asserts they agree).
  static constexpr int kMinMaskSide = 16;
  static constexpr int kMaxMaskSide = 128;

  absl::Status Check() const;
};

// Whether a stage 1 that reads `input` can be mirrored as asked (training's
// mirror augmentation, evaluation's test-time mirroring): rgb input flips its
// crops and takes no `mirror_features`; features input reads the mirrors from
// `mirror_features`, given exactly when mirroring.
absl::Status CheckMirrorInput(const std::string& input, bool mirror,
                              const std::string& mirror_features);

// The side of the RGB crops an "rgb" stage 1 takes.
constexpr int kRgbInputSize = 64;

// The encoder an "rgb" stage 1 trains in front of its network: crops at
// kRgbInputSize, `rgb_blocks` blocks, the own encoders' defaults otherwise.
OwnEncoderConfig RgbEncoderConfig(const PoseNetConfig& config);

// The side at which stage 2 compares the object's mask with a D-mask, in the
// feature crop's frame: 128 for "paper", 32 for "compact".
int Stage2Side(const PoseNetConfig& config);

// The training schedule both stages share (the paper's): Adam, a step decay
// of the learning rate, early stopping.
struct PoseSchedule {
  int epochs = 10;
  int batch = 20;
  double learning_rate = 1e-3;
  int decay_every = 3;  // epochs per step of the learning rate
  double decay = 0.1;   // its factor
  int patience = 3;     // stop after this many epochs without a better validation accuracy
  uint64_t seed = 1;
  int threads = 0;  // 0: all cores
  bool progress = true;

  static constexpr int kMaxEpochs = 1000;
  static constexpr int kMinBatch = 2, kMaxBatch = 4096;

  absl::Status Check() const;
};

struct Stage1TrainingOptions {
  PoseNetConfig net;
  std::string dataset;      // a Pix3D root
  std::string annotations;  // default: DATASET/pix3d.json; or a split file
  std::string features;     // its feature file (dmask features); none for rgb input
  std::string out;          // the model folder
  PoseSchedule schedule;
  double validation = 0.1;  // share of the training samples held out, by a seeded hash of the image
  double fraction = 1.0;    // share of the rest used (the low-data experiments)
  // Mirror augmentation: each training sample of a batch is read, by a seeded
  // draw, as its crop or as its mirror with the mirrored azimuth label
  // (MirroredAzimuthBins, posenet/stage1.h); validation reads the crops. The
  // mirrors (MirroredStage1Samples): rgb input flips its crops; features
  // input reads `mirror_features`, the features of the same images' mirrored
  // crops (dmask features --mirror), given exactly when mirroring.
  bool mirror = false;
  std::string mirror_features;

  absl::Status Check() const;
};

struct Stage2TrainingOptions {
  std::string variant = "compact";  // "paper" or "compact"; channels and bins are stage 1's
  std::string dataset;              // a Pix3D root
  std::string annotations;          // default: DATASET/pix3d.json; or a split file
  std::string features;             // its feature file
  std::string cache;                // D-masks of its CAD models (dmask precompute DATASET)
  std::string model;                // the model folder, holding stage 1
  int candidates = 3;               // stage 1's most probable azimuth bins weighed
  double dropout = 0.5;
  PoseSchedule schedule;

  static constexpr int kMinCandidates = 2, kMaxCandidates = 16;

  absl::Status Check() const;
};

// `dmask eval` (posenet/evaluate.h).
struct PoseEvalOptions {
  std::string dataset;      // a Pix3D root
  std::string annotations;  // default: DATASET/pix3d.json; or a split file
  std::string features;     // its feature file
  // Test-time mirroring: stage 1 answers AverageMirrored (posenet/stage1.h)
  // over each crop and its mirror, and stage 2 checks that answer's
  // candidates. The mirrors as in Stage1TrainingOptions: a stage 1 on rgb
  // flips its crops; one on features reads `mirror_features` (dmask features
  // --mirror), given exactly when mirroring.
  bool mirror = false;
  std::string mirror_features;
  std::string model;              // the model folder
  std::string cache;              // D-masks of the dataset's CAD models; empty: stage 1 only
  std::string cad = "retrieved";  // or "annotated": the CAD model stage 2 sees
  bool refine = false;            // add two_stage_refined (needs the CAD models' sources)
  RefineOptions refine_options;
  int threads = 0;  // 0: all cores

  absl::Status Check() const;
};

}  // namespace dmask
