#pragma once

// An Embree 3 scene of one triangle mesh, built once and shared by every view
// of that mesh. Triangles are hit from either side (no culling), and the
// scene is built robust (watertight), so rays through shared edges never
// leak. Thread safe: any number of threads may trace at once.

#include <cstdint>
#include <memory>
#include <opencv2/core.hpp>

#include "absl/status/statusor.h"
#include "renderer/camera.h"
#include "renderer/mesh.h"

typedef struct RTCSceneTy* RTCScene;

namespace dmask {

struct RayCasterOptions {
  enum class BuildQuality { kLow, kMedium, kHigh };
  // Embree's default. Low, medium and high render the default library
  // equally fast, within noise (bench/RESULTS.md).
  BuildQuality build_quality = BuildQuality::kMedium;
};

// An uncropped rendering at an arbitrary camera. Which images are filled
// depends on the request; unfilled ones stay empty.
struct RenderedImages {
  cv::Mat1b silhouette;  // 255 where the pixel's central ray hits
  cv::Mat1f depth;       // distance along the forward axis; 0 on background
  cv::Mat3f normals;     // unit normals in camera coordinates (x right, y down,
                         // z forward), facing the camera; 0 on background
};

class RayCaster {
 public:
  ~RayCaster();
  RayCaster(const RayCaster&) = delete;
  RayCaster& operator=(const RayCaster&) = delete;

  // Copies `mesh` into Embree's buffers; the mesh may go away afterwards.
  static absl::StatusOr<std::unique_ptr<RayCaster>> Create(const TriangleMesh& mesh,
                                                           const RayCasterOptions& options = {});

  RTCScene scene() const { return scene_; }

  // One ray per pixel centre.
  absl::StatusOr<RenderedImages> Render(const CameraFrame& camera, const Intrinsics& intrinsics,
                                        bool depth_and_normals) const;

 private:
  explicit RayCaster(RTCScene scene) : scene_(scene) {}
  RTCScene scene_;
};

}  // namespace dmask
