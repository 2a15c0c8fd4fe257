#pragma once

// The pose work's view of a dataset: each sample's frozen features (from a
// feature file made by `dmask features`, matched by image name) with its
// labels under a bin grid, held in memory as tensors; for stage 2 also each
// sample's object mask, cropped like its features.

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "dataset/pix3d.h"
#include "midlevel/object_crop.h"
#include "torch/types.h"

namespace dmask {

struct PoseSamples {
  torch::Tensor features;                          // N×C×16×16 float (RGB: N×3×S×S)
  torch::Tensor azimuth;                           // N long: the plain bins (training labels)
  torch::Tensor elevation;                         // N long
  std::vector<std::vector<int>> accepted_azimuth;  // per sample: bins correct at evaluation
  std::vector<ViewAngles> angles;                  // per sample: the true continuous view
  std::vector<std::string> images, categories;
  std::vector<std::string> models;  // the annotated CAD models, as pix3d.json names them
  GridSpec grid;
  double crop_margin = ObjectCropOptions().margin;  // of the features' crop (the feature file's)
  // The feature file's encoders ([{task, path, hash, input_size}]); empty for RGB.
  nlohmann::json encoders = nlohmann::json::array();
  bool mirrored = false;  // the features are of mirrored crops (dmask features --mirror)
  // Filled by LoadSampleMasks(): N×1×R×R uint8 (0–255), each sample's object
  // mask in its feature crop's frame, and that mask's file.
  torch::Tensor masks;
  std::vector<std::string> mask_paths;
  // The same masks at the side stage 1 reads them (PoseNetConfig::mask_side),
  // for a stage 1 that does (LoadStage1Samples); else undefined.
  torch::Tensor stage1_masks;

  int64_t size() const { return static_cast<int64_t>(images.size()); }
  // The samples at `rows`, in that order.
  PoseSamples Select(const std::vector<int64_t>& rows) const;
};

// Reads the annotations (`annotations`, default ROOT/pix3d.json) of a dataset
// and every sample's record in `features`. A sample without a record, or a
// damaged record, is an error naming the image.
absl::StatusOr<PoseSamples> LoadPoseSamples(const std::string& dataset_root,
                                            const std::string& annotations,
                                            const std::string& features, const GridSpec& grid);

// The same samples with their RGB crops (3×S×S, the mid-level encoders'
// crop: midlevel/object_crop.h) in place of features: the input of the
// scratch baseline. An unreadable image is an error naming it.
absl::StatusOr<PoseSamples> LoadRgbPoseSamples(const std::string& dataset_root,
                                               const std::string& annotations, const GridSpec& grid,
                                               int size, int threads);

// The rows `rows` of N×1×R×R uint8 masks (a PoseSamples' masks or
// stage1_masks) as float in [0, 1]; undefined when `masks` is.
torch::Tensor MaskRows(const torch::Tensor& masks, const torch::Tensor& rows);

// Reads the object mask of every sample of `samples` (loaded from the same
// annotations) and crops it as its features were cropped, at side R: the
// annotation's predicted_mask when it has one (a detector's mask: what a
// query brings at test time), else its mask. A missing or unreadable mask is
// an error naming it. Fills samples->masks, or `*into` when given (the
// same samples' stage1_masks). samples->masks shares samples->stage1_masks
// when those are already at side R (both are only read).
absl::Status LoadSampleMasks(const std::string& dataset_root, const std::string& annotations,
                             int side, int threads, PoseSamples* samples,
                             torch::Tensor* into = nullptr);

}  // namespace dmask
