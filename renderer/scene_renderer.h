#pragma once

// Shaded rendering of a scene of several meshes for the synthetic datasets:
// Lambertian surfaces (material colour or texture through the meshes' UVs),
// ambient light plus point lights with ray-traced hard shadows, a pinhole
// camera, n×n samples per pixel for the colour. Alongside the colour it
// returns, from each pixel's central ray (the ray RayCaster traces, so masks
// agree with D-mask silhouettes): which mesh was hit, surface normals,
// re-shading and depth. Create() builds the Embree scene once; Render() is
// const and thread safe.

#include <Eigen/Core>
#include <memory>
#include <opencv2/core.hpp>
#include <vector>

#include "absl/status/statusor.h"
#include "renderer/camera.h"
#include "renderer/mesh.h"

typedef struct RTCSceneTy* RTCScene;

namespace dmask {

struct SceneMaterial {
  Eigen::Vector3f albedo = Eigen::Vector3f::Constant(0.5f);  // linear RGB
  // Linear RGB, multiplied with `albedo`, sampled bilinearly with wrap-around
  // at (u·scale, v·scale); row 0 is v = 1, as OBJ's v points up.
  std::shared_ptr<const cv::Mat3f> texture;
  float texture_scale = 1.0f;
};

struct SceneMesh {
  TriangleMesh mesh;  // world coordinates; texcoords needed for textures
  // Indexed by mesh.triangle_materials (all use materials[0] without them).
  std::vector<SceneMaterial> materials;
  uint8_t label = 0;  // reported per pixel; kNoHit is reserved
};

struct PointLight {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Vector3f colour = Eigen::Vector3f::Ones();  // linear radiance reaching the scene
};

struct ShadingOptions {
  int supersampling = 2;  // n×n colour samples per pixel
  Eigen::Vector3f ambient = Eigen::Vector3f::Constant(0.2f);
  bool shadows = true;

  absl::Status Check() const;
};

struct ShadedImages {
  static constexpr uint8_t kNoHit = 255;
  cv::Mat3f colour;     // linear RGB (channel order R, G, B)
  cv::Mat1b labels;     // SceneMesh::label of the central ray's hit, kNoHit for none
  cv::Mat3f normals;    // unit, camera coordinates: x right, y up, z toward the camera
  cv::Mat1f reshading;  // n·(toward the camera): shading by a light at the camera, no albedo
  cv::Mat1f depth;      // distance along the forward axis; 0 where nothing is hit
};

class SceneRenderer {
 public:
  ~SceneRenderer();
  SceneRenderer(const SceneRenderer&) = delete;
  SceneRenderer& operator=(const SceneRenderer&) = delete;

  static absl::StatusOr<std::unique_ptr<SceneRenderer>> Create(std::vector<SceneMesh> meshes);

  absl::StatusOr<ShadedImages> Render(const CameraFrame& camera, const Intrinsics& intrinsics,
                                      const std::vector<PointLight>& lights,
                                      const ShadingOptions& options) const;

 private:
  SceneRenderer(RTCScene scene, std::vector<SceneMesh> meshes);

  // The surface colour at a hit: material colour times texture.
  Eigen::Vector3f Albedo(unsigned geometry, unsigned primitive, float u, float v) const;

  RTCScene scene_;
  std::vector<SceneMesh> meshes_;  // by Embree geometry id
};

// sRGB ↔ linear, per channel in [0, 1].
float SrgbToLinear(float value);
float LinearToSrgb(float value);

}  // namespace dmask
