#include "scene/fuse.h"

#include <chrono>
#include <cmath>
#include <cstring>
#include <opencv2/imgcodecs.hpp>

#include "absl/container/flat_hash_map.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "codec/image_io.h"
#include "util/file.h"
#include "util/parallel.h"
#include "util/status.h"

namespace dmask {
namespace {

// Voxel coordinates in 21 bits each: ±1 million voxels along every axis.
constexpr int64_t kVoxelRange = int64_t{1} << 20;

// Sums in micrometres: integer sums are the same in any order, so the
// cloud is the same for any --jobs.
constexpr double kSumUnitsPerMetre = 1e6;

struct VoxelSum {
  int64_t x = 0, y = 0, z = 0;
  uint32_t r = 0, g = 0, b = 0, count = 0;
};
using VoxelMap = absl::flat_hash_map<uint64_t, VoxelSum>;

bool VoxelKey(const Eigen::Vector3d& point, double voxel, uint64_t* key) {
  uint64_t packed = 0;
  for (int k = 0; k < 3; ++k) {
    const double cell = std::floor(point[k] / voxel);
    if (!(cell >= -kVoxelRange && cell < kVoxelRange)) return false;
    packed = (packed << 21) | static_cast<uint64_t>(static_cast<int64_t>(cell) + kVoxelRange);
  }
  *key = packed;
  return true;
}

void Add(VoxelMap* map, uint64_t key, const VoxelSum& sum) {
  VoxelSum& into = (*map)[key];
  into.x += sum.x;
  into.y += sum.y;
  into.z += sum.z;
  into.r += sum.r;
  into.g += sum.g;
  into.b += sum.b;
  into.count += sum.count;
}

absl::Status FuseImage(const PosedImage& image, double depth_scale, const FuseOptions& options,
                       VoxelMap* map, int64_t* readings) {
  if (image.depth_path.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat("image '", image.name, "' has no depth image; fusing needs one per image"));
  }
  DMASK_ASSIGN_OR_RETURN(const cv::Mat colour, ReadImage(image.image_path, cv::IMREAD_COLOR));
  DMASK_ASSIGN_OR_RETURN(const cv::Mat depth, ReadImage(image.depth_path, cv::IMREAD_ANYDEPTH));
  const Intrinsics& in = image.intrinsics;
  if (depth.type() != CV_16UC1) {
    return absl::InvalidArgumentError(
        absl::StrCat(image.depth_path, ": a depth image must be 16-bit, one channel"));
  }
  if (colour.cols != in.width || colour.rows != in.height || depth.size() != colour.size()) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "image '%s': the photograph is %dx%d, its depth image %dx%d, the camera %dx%d", image.name,
        colour.cols, colour.rows, depth.cols, depth.rows, in.width, in.height));
  }
  const Eigen::Matrix3d to_world = image.rotation.transpose();
  const Eigen::Vector3d centre = image.Centre();
  for (int row = 0; row < depth.rows; row += options.stride) {
    const uint16_t* depth_row = depth.ptr<uint16_t>(row);
    const cv::Vec3b* colour_row = colour.ptr<cv::Vec3b>(row);
    const double y = (row + 0.5 - in.cy) / in.fy;
    for (int col = 0; col < depth.cols; col += options.stride) {
      const double z = depth_row[col] * depth_scale;
      if (z <= 0 || z > options.max_depth_m) continue;
      const Eigen::Vector3d camera((col + 0.5 - in.cx) / in.fx * z, y * z, z);
      const Eigen::Vector3d world = to_world * camera + centre;
      uint64_t key;
      if (!VoxelKey(world, options.voxel_m, &key)) continue;
      const cv::Vec3b bgr = colour_row[col];
      const Eigen::Vector3d units = (world * kSumUnitsPerMetre).array().round();
      Add(map, key,
          {static_cast<int64_t>(units.x()), static_cast<int64_t>(units.y()),
           static_cast<int64_t>(units.z()), bgr[2], bgr[1], bgr[0], 1});
      ++*readings;
    }
  }
  if (static_cast<int64_t>(map->size()) > options.max_voxels) {
    return absl::ResourceExhaustedError(
        absl::StrFormat("the cloud passed %d voxels of %g m; raise --voxel or --max-voxels",
                        options.max_voxels, options.voxel_m));
  }
  return absl::OkStatus();
}

std::string Ply(const VoxelMap& map) {
  const std::string header = absl::StrCat(
      "ply\nformat binary_little_endian 1.0\ncomment dmask scene fuse\nelement vertex ", map.size(),
      "\nproperty float x\nproperty float y\nproperty float z\nproperty uchar red\n"
      "property uchar green\nproperty uchar blue\nend_header\n");
  constexpr size_t kPointBytes = 3 * sizeof(float) + 3;
  std::string out(header.size() + map.size() * kPointBytes, '\0');
  std::memcpy(out.data(), header.data(), header.size());
  // In key order: the same file for any --jobs.
  std::vector<std::pair<uint64_t, const VoxelSum*>> sorted;
  sorted.reserve(map.size());
  for (const auto& [key, sum] : map) sorted.emplace_back(key, &sum);
  std::sort(sorted.begin(), sorted.end());
  char* cursor = out.data() + header.size();
  for (const auto& [key, sum] : sorted) {
    const double scale = 1.0 / (kSumUnitsPerMetre * sum->count);
    const float xyz[3] = {static_cast<float>(sum->x * scale), static_cast<float>(sum->y * scale),
                          static_cast<float>(sum->z * scale)};
    std::memcpy(cursor, xyz, sizeof(xyz));
    cursor += sizeof(xyz);
    for (const uint32_t channel : {sum->r, sum->g, sum->b}) {
      *cursor++ = static_cast<char>((channel + sum->count / 2) / sum->count);
    }
  }
  return out;
}

}  // namespace

absl::Status FuseOptions::Check() const {
  if (!(voxel_m >= kMinVoxelM && voxel_m <= kMaxVoxelM)) {
    return absl::InvalidArgumentError(
        absl::StrCat("voxel size must be in ", kMinVoxelM, "..", kMaxVoxelM, " m"));
  }
  if (!(max_depth_m > 0 && max_depth_m <= kMaxDepthM)) {
    return absl::InvalidArgumentError(absl::StrCat("max depth must be in (0, ", kMaxDepthM, "] m"));
  }
  if (stride < 1 || stride > kMaxStride) {
    return absl::InvalidArgumentError(absl::StrCat("stride must be in 1..", kMaxStride));
  }
  if (max_voxels < 1) return absl::InvalidArgumentError("max voxels must be positive");
  return absl::OkStatus();
}

absl::StatusOr<FuseSummary> FusePointCloud(const PosedImageSet& set, const FuseOptions& options,
                                           const std::string& ply_path) {
  DMASK_RETURN_IF_ERROR(options.Check());
  const auto start = std::chrono::steady_clock::now();
  const int threads = std::max(1, options.jobs > 0 ? options.jobs : HardwareThreads());
  std::vector<VoxelMap> maps(static_cast<size_t>(threads));
  std::vector<int64_t> readings(static_cast<size_t>(threads), 0);
  DMASK_RETURN_IF_ERROR(
      ParallelForStatus(static_cast<int64_t>(set.images.size()), threads,
                        options.progress ? "fuse" : "", [&](int64_t k, int worker) {
                          return FuseImage(set.images[static_cast<size_t>(k)], set.depth_scale,
                                           options, &maps[static_cast<size_t>(worker)],
                                           &readings[static_cast<size_t>(worker)]);
                        }));
  VoxelMap& cloud = maps[0];
  for (size_t w = 1; w < maps.size(); ++w) {
    for (const auto& [key, sum] : maps[w]) Add(&cloud, key, sum);
    VoxelMap().swap(maps[w]);
  }
  FuseSummary summary;
  summary.images = static_cast<int64_t>(set.images.size());
  for (const int64_t count : readings) summary.depth_readings += count;
  summary.points = static_cast<int64_t>(cloud.size());
  if (summary.points > options.max_voxels) {
    return absl::ResourceExhaustedError(
        absl::StrFormat("the cloud holds %d voxels of %g m, over %d; raise --voxel or --max-voxels",
                        summary.points, options.voxel_m, options.max_voxels));
  }
  DMASK_RETURN_IF_ERROR(WriteFileAtomically(ply_path, Ply(cloud)));
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace dmask
