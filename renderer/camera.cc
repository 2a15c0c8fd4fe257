#include "renderer/camera.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"

namespace dmask {
namespace {

constexpr double kDegrees = M_PI / 180.0;

}  // namespace

CameraFrame CameraFrame::Spec(double azimuth_deg, double elevation_deg, double distance,
                              double inplane_deg) {
  const double theta = azimuth_deg * kDegrees;
  const double phi = elevation_deg * kDegrees;
  CameraFrame frame;
  frame.position = distance * Eigen::Vector3d(std::sin(theta) * std::cos(phi), std::sin(phi),
                                              -std::cos(theta) * std::cos(phi));
  frame.forward = -frame.position / distance;
  frame.up = Eigen::Vector3d(-std::sin(theta) * std::sin(phi), std::cos(phi),
                             std::cos(theta) * std::sin(phi));
  frame.right = frame.forward.cross(frame.up);
  if (inplane_deg != 0.0) {
    const double psi = inplane_deg * kDegrees;
    const Eigen::Vector3d right = std::cos(psi) * frame.right + std::sin(psi) * frame.up;
    const Eigen::Vector3d up = -std::sin(psi) * frame.right + std::cos(psi) * frame.up;
    frame.right = right;
    frame.up = up;
  }
  return frame;
}

Intrinsics Intrinsics::FromVerticalFov(double fov_deg, int width, int height) {
  Intrinsics intrinsics;
  intrinsics.width = width;
  intrinsics.height = height;
  intrinsics.fy = 0.5 * height / std::tan(0.5 * fov_deg * kDegrees);
  intrinsics.fx = intrinsics.fy;
  intrinsics.cx = 0.5 * width;
  intrinsics.cy = 0.5 * height;
  return intrinsics;
}

absl::Status Intrinsics::Check() const {
  if (width <= 0 || height <= 0 || width > 16384 || height > 16384) {
    return absl::InvalidArgumentError(
        absl::StrCat("image size ", width, "x", height, " is outside 1..16384"));
  }
  if (!(fx > 0) || !(fy > 0) || !std::isfinite(fx) || !std::isfinite(fy) || !std::isfinite(cx) ||
      !std::isfinite(cy)) {
    return absl::InvalidArgumentError("intrinsics need finite fx, fy > 0 and cx, cy");
  }
  return absl::OkStatus();
}

double GridSpec::AzimuthCenter(int bin) const { return bin * 360.0 / azimuth_bins; }

double GridSpec::ElevationCenter(int bin) const { return (bin + 0.5) * 100.0 / elevation_bins; }

int GridSpec::AzimuthBin(double azimuth_deg) const {
  if (!std::isfinite(azimuth_deg)) return 0;
  const double width = 360.0 / azimuth_bins;
  return std::min(azimuth_bins - 1,
                  static_cast<int>(WrapAzimuth(azimuth_deg + 0.5 * width) / width));
}

int GridSpec::ElevationBin(double elevation_deg) const {
  if (std::isnan(elevation_deg)) return 0;
  if (elevation_deg >= 100.0) return elevation_bins - 1;
  if (elevation_deg < 0.0) return 0;
  const int bin = static_cast<int>(std::floor(elevation_deg * elevation_bins / 100.0));
  return std::clamp(bin, 0, elevation_bins - 1);
}

double GridSpec::AzimuthOverlap() const {
  if (azimuth_bins < 2) return 0.0;
  return (360.0 / (azimuth_bins - 1) - 360.0 / azimuth_bins) / 2;
}

bool GridSpec::AzimuthCorrect(double true_azimuth_deg, int bin) const {
  return AzimuthDistance(true_azimuth_deg, AzimuthCenter(bin)) <=
         180.0 / azimuth_bins + AzimuthOverlap();
}

double WrapAzimuth(double azimuth_deg) {
  const double wrapped = std::fmod(azimuth_deg, 360.0);
  return wrapped < 0 ? wrapped + 360.0 : wrapped;
}

double AzimuthDistance(double a_deg, double b_deg) {
  const double difference = std::fabs(std::fmod(a_deg - b_deg, 360.0));
  return std::min(difference, 360.0 - difference);
}

ViewAngles AnglesFromExtrinsics(const Eigen::Matrix3d& rotation,
                                const Eigen::Vector3d& translation) {
  const Eigen::Vector3d center = -rotation.transpose() * translation;
  ViewAngles angles;
  angles.elevation_deg = std::atan2(center.y(), std::hypot(center.x(), center.z())) / kDegrees;
  angles.azimuth_deg = std::atan2(center.x(), -center.z()) / kDegrees;
  if (angles.azimuth_deg < 0) angles.azimuth_deg += 360.0;
  if (angles.azimuth_deg >= 360.0) angles.azimuth_deg -= 360.0;
  const Extrinsics view =
      ExtrinsicsFromCamera(CameraFrame::Spec(angles.azimuth_deg, angles.elevation_deg, 1.0));
  const Eigen::Matrix3d inplane = rotation * view.rotation.transpose();
  angles.inplane_deg = std::atan2(-inplane(0, 1), inplane(0, 0)) / kDegrees;
  if (angles.inplane_deg <= -180.0) angles.inplane_deg += 360.0;
  return angles;
}

Extrinsics ExtrinsicsFromCamera(const CameraFrame& camera) {
  Extrinsics extrinsics;
  extrinsics.rotation.row(0) = -camera.right;
  extrinsics.rotation.row(1) = camera.up;
  extrinsics.rotation.row(2) = camera.forward;
  extrinsics.translation = -extrinsics.rotation * camera.position;
  return extrinsics;
}

CameraFrame CameraFromExtrinsics(const Extrinsics& extrinsics) {
  CameraFrame camera;
  camera.right = -extrinsics.rotation.row(0).transpose();
  camera.up = extrinsics.rotation.row(1).transpose();
  camera.forward = extrinsics.rotation.row(2).transpose();
  camera.position = -extrinsics.rotation.transpose() * extrinsics.translation;
  return camera;
}

Intrinsics IntrinsicsFromPix3d(double focal_px, double cx, double cy, int width, int height) {
  Intrinsics intrinsics;
  intrinsics.width = width;
  intrinsics.height = height;
  intrinsics.fx = focal_px;
  intrinsics.fy = focal_px;
  intrinsics.cx = cx;
  intrinsics.cy = cy;
  return intrinsics;
}

absl::Status GridSpec::Check() const {
  if (azimuth_bins < 1 || azimuth_bins > kMaxAzimuthBins) {
    return absl::InvalidArgumentError(
        absl::StrCat("azimuth bins must be in 1..", kMaxAzimuthBins, ", got ", azimuth_bins));
  }
  if (elevation_bins < 1 || elevation_bins > kMaxElevationBins) {
    return absl::InvalidArgumentError(
        absl::StrCat("elevation bins must be in 1..", kMaxElevationBins, ", got ", elevation_bins));
  }
  return absl::OkStatus();
}

}  // namespace dmask
