#include "renderer/scene_renderer.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "absl/strings/str_cat.h"
#include "renderer/embree_device.h"

namespace dmask {
namespace {

// Bilinear, wrapping, v up.
Eigen::Vector3f SampleTexture(const cv::Mat3f& texture, float u, float v) {
  const float x = (u - std::floor(u)) * static_cast<float>(texture.cols) - 0.5f;
  const float y = (1.0f - (v - std::floor(v))) * static_cast<float>(texture.rows) - 0.5f;
  const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
  const float fx = x - static_cast<float>(x0), fy = y - static_cast<float>(y0);
  auto at = [&](int column, int row) {
    column = ((column % texture.cols) + texture.cols) % texture.cols;
    row = ((row % texture.rows) + texture.rows) % texture.rows;
    const cv::Vec3f& p = texture(row, column);
    return Eigen::Vector3f(p[0], p[1], p[2]);
  };
  return (1 - fy) * ((1 - fx) * at(x0, y0) + fx * at(x0 + 1, y0)) +
         fy * ((1 - fx) * at(x0, y0 + 1) + fx * at(x0 + 1, y0 + 1));
}

RTCRayHit MakeRay(const Eigen::Vector3f& origin, const Eigen::Vector3f& direction, float tnear,
                  float tfar) {
  RTCRayHit ray{};
  ray.ray.org_x = origin.x();
  ray.ray.org_y = origin.y();
  ray.ray.org_z = origin.z();
  ray.ray.dir_x = direction.x();
  ray.ray.dir_y = direction.y();
  ray.ray.dir_z = direction.z();
  ray.ray.tnear = tnear;
  ray.ray.tfar = tfar;
  ray.ray.mask = 0xFFFFFFFFu;
  ray.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  ray.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  return ray;
}

}  // namespace

float SrgbToLinear(float value) {
  value = std::clamp(value, 0.0f, 1.0f);
  return value <= 0.04045f ? value / 12.92f : std::pow((value + 0.055f) / 1.055f, 2.4f);
}

float LinearToSrgb(float value) {
  value = std::clamp(value, 0.0f, 1.0f);
  return value <= 0.0031308f ? 12.92f * value : 1.055f * std::pow(value, 1.0f / 2.4f) - 0.055f;
}

absl::Status ShadingOptions::Check() const {
  if (supersampling < 1 || supersampling > 8) {
    return absl::InvalidArgumentError(
        absl::StrCat("supersampling must be in 1..8, got ", supersampling));
  }
  if (!ambient.allFinite() || ambient.minCoeff() < 0) {
    return absl::InvalidArgumentError("ambient light must be finite and non-negative");
  }
  return absl::OkStatus();
}

SceneRenderer::SceneRenderer(RTCScene scene, std::vector<SceneMesh> meshes)
    : scene_(scene), meshes_(std::move(meshes)) {}

SceneRenderer::~SceneRenderer() { rtcReleaseScene(scene_); }

absl::StatusOr<std::unique_ptr<SceneRenderer>> SceneRenderer::Create(
    std::vector<SceneMesh> meshes) {
  RTCDevice device = internal::EmbreeDevice();
  if (device == nullptr) return absl::InternalError("cannot create an Embree device");
  internal::LastEmbreeError().clear();
  RTCScene scene = rtcNewScene(device);
  rtcSetSceneFlags(scene, RTC_SCENE_FLAG_ROBUST);
  for (size_t m = 0; m < meshes.size(); ++m) {
    SceneMesh& item = meshes[m];
    if (item.label == ShadedImages::kNoHit) {
      rtcReleaseScene(scene);
      return absl::InvalidArgumentError(absl::StrCat("scene mesh ", m, " uses the reserved label"));
    }
    if (item.materials.empty()) item.materials.emplace_back();
    if (item.mesh.triangle_materials.size() != item.mesh.triangles.size()) {
      item.mesh.triangle_materials.assign(item.mesh.triangles.size(), 0);
    }
    for (uint16_t& material : item.mesh.triangle_materials) {
      if (material >= item.materials.size()) material = 0;
    }
    if (absl::Status status =
            internal::AttachTriangleMesh(scene, item.mesh, static_cast<unsigned>(m));
        !status.ok()) {
      rtcReleaseScene(scene);
      return status;
    }
  }
  if (absl::Status status = internal::CommitScene(scene); !status.ok()) {
    rtcReleaseScene(scene);
    return status;
  }
  return std::unique_ptr<SceneRenderer>(new SceneRenderer(scene, std::move(meshes)));
}

Eigen::Vector3f SceneRenderer::Albedo(unsigned geometry, unsigned primitive, float u,
                                      float v) const {
  const SceneMesh& item = meshes_[geometry];
  const SceneMaterial& material = item.materials[item.mesh.triangle_materials[primitive]];
  if (material.texture == nullptr || item.mesh.texcoords.empty()) return material.albedo;
  const auto& triangle = item.mesh.triangles[primitive];
  // Embree's (u, v) weigh vertices 1 and 2.
  const Eigen::Vector2f uv = (1 - u - v) * item.mesh.texcoords[triangle[0]] +
                             u * item.mesh.texcoords[triangle[1]] +
                             v * item.mesh.texcoords[triangle[2]];
  return material.albedo.cwiseProduct(SampleTexture(
      *material.texture, uv.x() * material.texture_scale, uv.y() * material.texture_scale));
}

absl::StatusOr<ShadedImages> SceneRenderer::Render(const CameraFrame& camera,
                                                   const Intrinsics& intrinsics,
                                                   const std::vector<PointLight>& lights,
                                                   const ShadingOptions& options) const {
  if (absl::Status status = intrinsics.Check(); !status.ok()) return status;
  if (absl::Status status = options.Check(); !status.ok()) return status;
  const int width = intrinsics.width, height = intrinsics.height;
  ShadedImages images;
  images.colour = cv::Mat3f(height, width, cv::Vec3f(0, 0, 0));
  images.labels = cv::Mat1b(height, width, ShadedImages::kNoHit);
  images.normals = cv::Mat3f(height, width, cv::Vec3f(0, 0, 0));
  images.reshading = cv::Mat1f(height, width, 0.0f);
  images.depth = cv::Mat1f(height, width, 0.0f);
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  const Eigen::Vector3f origin = camera.position.cast<float>();
  const Eigen::Vector3f forward = camera.forward.cast<float>();
  const Eigen::Vector3f right = camera.right.cast<float>();
  const Eigen::Vector3f up = camera.up.cast<float>();
  const float infinity = std::numeric_limits<float>::infinity();
  const int n = options.supersampling;
  const float weight = 1.0f / static_cast<float>(n * n);

  // Traces one ray through image point (x, y) in pixels; returns whether it hit.
  auto trace = [&](double x, double y, RTCRayHit* ray) {
    const float dx = static_cast<float>((x - intrinsics.cx) / intrinsics.fx);
    const float dy = static_cast<float>((intrinsics.cy - y) / intrinsics.fy);
    *ray = MakeRay(origin, forward + dx * right + dy * up, 0.0f, infinity);
    rtcIntersect1(scene_, &context, ray);
    return ray->hit.geomID != RTC_INVALID_GEOMETRY_ID;
  };
  auto facing_normal = [](const RTCRayHit& ray) {
    Eigen::Vector3f normal(ray.hit.Ng_x, ray.hit.Ng_y, ray.hit.Ng_z);
    const Eigen::Vector3f direction(ray.ray.dir_x, ray.ray.dir_y, ray.ray.dir_z);
    if (normal.dot(direction) > 0) normal = -normal;
    return normal.normalized();
  };

  for (int row = 0; row < height; ++row) {
    for (int column = 0; column < width; ++column) {
      RTCRayHit ray;
      if (trace(column + 0.5, row + 0.5, &ray)) {
        const Eigen::Vector3f normal = facing_normal(ray);
        const Eigen::Vector3f direction =
            Eigen::Vector3f(ray.ray.dir_x, ray.ray.dir_y, ray.ray.dir_z).normalized();
        images.labels(row, column) = meshes_[ray.hit.geomID].label;
        images.depth(row, column) = ray.ray.tfar;  // forward component of the direction is 1
        images.normals(row, column) =
            cv::Vec3f(normal.dot(right), normal.dot(up), -normal.dot(forward));
        images.reshading(row, column) = std::max(0.0f, -normal.dot(direction));
      }
      Eigen::Vector3f colour = Eigen::Vector3f::Zero();
      for (int sy = 0; sy < n; ++sy) {
        for (int sx = 0; sx < n; ++sx) {
          RTCRayHit sample;
          if (!trace(column + (sx + 0.5) / n, row + (sy + 0.5) / n, &sample)) continue;
          const Eigen::Vector3f normal = facing_normal(sample);
          const Eigen::Vector3f direction(sample.ray.dir_x, sample.ray.dir_y, sample.ray.dir_z);
          const Eigen::Vector3f point = origin + sample.ray.tfar * direction;
          const Eigen::Vector3f albedo =
              Albedo(sample.hit.geomID, sample.hit.primID, sample.hit.u, sample.hit.v);
          Eigen::Vector3f light_sum = options.ambient;
          for (const PointLight& light : lights) {
            Eigen::Vector3f to_light = light.position.cast<float>() - point;
            const float distance = to_light.norm();
            if (!(distance > 0)) continue;
            to_light /= distance;
            const float cosine = normal.dot(to_light);
            if (cosine <= 0) continue;
            if (options.shadows) {
              // Start off the surface, scaled to the scene, so a surface never
              // shadows itself.
              const float offset = 1e-4f * (1.0f + sample.ray.tfar);
              RTCRay shadow = MakeRay(point + offset * normal, to_light, 0.0f, distance).ray;
              rtcOccluded1(scene_, &context, &shadow);
              if (shadow.tfar < 0) continue;
            }
            light_sum += cosine * light.colour;
          }
          colour += weight * albedo.cwiseProduct(light_sum);
        }
      }
      images.colour(row, column) = cv::Vec3f(colour.x(), colour.y(), colour.z());
    }
  }
  return images;
}

}  // namespace dmask
