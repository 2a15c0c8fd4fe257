#include "renderer/raycaster.h"

#include <embree3/rtcore.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <string>

#include "absl/strings/str_cat.h"
#include "renderer/embree_device.h"

namespace dmask {
namespace internal {
namespace {

void RecordEmbreeError(void*, RTCError code, const char* message) {
  LastEmbreeError() = absl::StrCat("Embree error ", static_cast<int>(code), ": ",
                                   message != nullptr ? message : "");
}

}  // namespace

std::string& LastEmbreeError() {
  thread_local std::string error;
  return error;
}

RTCDevice EmbreeDevice() {
  static RTCDevice device = [] {
    RTCDevice created = rtcNewDevice("verbose=0");
    if (created != nullptr) rtcSetDeviceErrorFunction(created, RecordEmbreeError, nullptr);
    return created;
  }();
  return device;
}

absl::Status AttachTriangleMesh(RTCScene scene, const TriangleMesh& mesh, unsigned geometry_id) {
  RTCGeometry geometry = rtcNewGeometry(EmbreeDevice(), RTC_GEOMETRY_TYPE_TRIANGLE);
  auto* vertices = static_cast<float*>(rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_VERTEX, 0,
                                                               RTC_FORMAT_FLOAT3, 3 * sizeof(float),
                                                               mesh.vertices.size()));
  auto* indices = static_cast<uint32_t*>(
      rtcSetNewGeometryBuffer(geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                              3 * sizeof(uint32_t), mesh.triangles.size()));
  if (vertices == nullptr || indices == nullptr) {
    rtcReleaseGeometry(geometry);
    return absl::ResourceExhaustedError(
        absl::StrCat("cannot allocate Embree buffers: ", LastEmbreeError()));
  }
  for (size_t v = 0; v < mesh.vertices.size(); ++v) {
    for (int axis = 0; axis < 3; ++axis) vertices[3 * v + axis] = mesh.vertices[v][axis];
  }
  std::memcpy(indices, mesh.triangles.data(), mesh.triangles.size() * 3 * sizeof(uint32_t));
  rtcCommitGeometry(geometry);
  rtcAttachGeometryByID(scene, geometry, geometry_id);
  rtcReleaseGeometry(geometry);
  return absl::OkStatus();
}

absl::Status CommitScene(RTCScene scene) {
  rtcCommitScene(scene);
  if (rtcGetDeviceError(EmbreeDevice()) != RTC_ERROR_NONE || !LastEmbreeError().empty()) {
    return absl::ResourceExhaustedError(
        absl::StrCat("cannot build the Embree scene: ", LastEmbreeError()));
  }
  return absl::OkStatus();
}

}  // namespace internal

RayCaster::~RayCaster() { rtcReleaseScene(scene_); }

absl::StatusOr<std::unique_ptr<RayCaster>> RayCaster::Create(const TriangleMesh& mesh,
                                                             const RayCasterOptions& options) {
  if (mesh.triangles.empty()) {
    return absl::InvalidArgumentError("cannot build a ray-casting scene of an empty mesh");
  }
  RTCDevice device = internal::EmbreeDevice();
  if (device == nullptr) return absl::InternalError("cannot create an Embree device");
  internal::LastEmbreeError().clear();
  RTCScene scene = rtcNewScene(device);
  rtcSetSceneFlags(scene, RTC_SCENE_FLAG_ROBUST);
  switch (options.build_quality) {
    case RayCasterOptions::BuildQuality::kLow:
      rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_LOW);
      break;
    case RayCasterOptions::BuildQuality::kMedium:
      rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_MEDIUM);
      break;
    case RayCasterOptions::BuildQuality::kHigh:
      rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_HIGH);
      break;
  }
  absl::Status status = internal::AttachTriangleMesh(scene, mesh, 0);
  if (status.ok()) status = internal::CommitScene(scene);
  if (!status.ok()) {
    rtcReleaseScene(scene);
    return status;
  }
  return std::unique_ptr<RayCaster>(new RayCaster(scene));
}

absl::StatusOr<RenderedImages> RayCaster::Render(const CameraFrame& camera,
                                                 const Intrinsics& intrinsics,
                                                 bool depth_and_normals) const {
  if (absl::Status status = intrinsics.Check(); !status.ok()) return status;
  RenderedImages images;
  images.silhouette = cv::Mat1b(intrinsics.height, intrinsics.width, uint8_t{0});
  if (depth_and_normals) {
    images.depth = cv::Mat1f(intrinsics.height, intrinsics.width, 0.0f);
    images.normals = cv::Mat3f(intrinsics.height, intrinsics.width, cv::Vec3f(0, 0, 0));
  }
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  const Eigen::Vector3f origin = camera.position.cast<float>();
  const Eigen::Vector3f forward = camera.forward.cast<float>();
  const Eigen::Vector3f right = camera.right.cast<float>();
  const Eigen::Vector3f up = camera.up.cast<float>();
  constexpr int kWidth = 8;
  alignas(32) int valid[kWidth];
  RTCRayHit8 packet;
  for (int row = 0; row < intrinsics.height; ++row) {
    const float y = static_cast<float>((intrinsics.cy - (row + 0.5)) / intrinsics.fy);
    for (int column = 0; column < intrinsics.width; column += kWidth) {
      for (int k = 0; k < kWidth; ++k) {
        const int i = column + k;
        valid[k] = i < intrinsics.width ? -1 : 0;
        const float x = static_cast<float>((i + 0.5 - intrinsics.cx) / intrinsics.fx);
        const Eigen::Vector3f direction = forward + x * right + y * up;
        packet.ray.org_x[k] = origin.x();
        packet.ray.org_y[k] = origin.y();
        packet.ray.org_z[k] = origin.z();
        packet.ray.dir_x[k] = direction.x();
        packet.ray.dir_y[k] = direction.y();
        packet.ray.dir_z[k] = direction.z();
        packet.ray.tnear[k] = 0.0f;
        packet.ray.tfar[k] = std::numeric_limits<float>::infinity();
        packet.ray.time[k] = 0.0f;
        packet.ray.mask[k] = 0xFFFFFFFFu;
        packet.ray.id[k] = static_cast<unsigned>(k);
        packet.ray.flags[k] = 0;
        packet.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
      }
      if (depth_and_normals) {
        rtcIntersect8(valid, scene_, &context, &packet);
      } else {
        rtcOccluded8(valid, scene_, &context, &packet.ray);
      }
      for (int k = 0; k < kWidth && column + k < intrinsics.width; ++k) {
        const int i = column + k;
        const bool hit = depth_and_normals ? packet.hit.geomID[k] != RTC_INVALID_GEOMETRY_ID
                                           : packet.ray.tfar[k] < 0.0f;
        if (!hit) continue;
        images.silhouette(row, i) = 255;
        if (!depth_and_normals) continue;
        // The direction's forward component is 1, so t is the z-depth.
        images.depth(row, i) = packet.ray.tfar[k];
        Eigen::Vector3f normal(packet.hit.Ng_x[k], packet.hit.Ng_y[k], packet.hit.Ng_z[k]);
        const Eigen::Vector3f direction(packet.ray.dir_x[k], packet.ray.dir_y[k],
                                        packet.ray.dir_z[k]);
        if (normal.dot(direction) > 0) normal = -normal;
        normal.normalize();
        images.normals(row, i) = cv::Vec3f(normal.dot(right), -normal.dot(up), normal.dot(forward));
      }
    }
  }
  return images;
}

}  // namespace dmask
