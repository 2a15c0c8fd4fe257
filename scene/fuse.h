#pragma once

// Posed depth images → one coloured point cloud of the scene (binary PLY:
// float x, y, z in world metres, uchar red, green, blue), the input that
// LabelCloud annotates. Points are averaged per voxel, so memory grows with
// the scene's surface, not with the number of images. Thread safe.

#include <cstdint>
#include <string>

#include "absl/status/statusor.h"
#include "scene/posed_images.h"

namespace dmask {

struct FuseOptions {
  // The limits Check() holds the fields to (and the flags read).
  static constexpr double kMinVoxelM = 1e-4, kMaxVoxelM = 10, kMaxDepthM = 1000;
  static constexpr int kMaxStride = 64;

  double voxel_m = 0.02;     // voxel edge; one point per occupied voxel
  double max_depth_m = 8.0;  // farther depth readings are dropped
  int stride = 1;            // every stride-th pixel in each direction
  // The most voxels the cloud may hold (about 60 bytes each while fusing);
  // more fails the run naming the voxel size to raise.
  int64_t max_voxels = 30'000'000;
  int jobs = 0;          // 0: all cores
  bool progress = true;  // a progress bar when stderr is a terminal

  absl::Status Check() const;
};

struct FuseSummary {
  int64_t images = 0;
  int64_t depth_readings = 0;  // valid pixels back-projected
  int64_t points = 0;          // voxels in the cloud
  double seconds = 0;
};

// Fuses every image of `set` (each must have a depth image, the same size as
// its photograph) into `ply_path`, written atomically.
absl::StatusOr<FuseSummary> FusePointCloud(const PosedImageSet& set, const FuseOptions& options,
                                           const std::string& ply_path);

}  // namespace dmask
