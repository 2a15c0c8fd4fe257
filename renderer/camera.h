#pragma once

// The camera and bins of the geometry spec (shared/spec/geometry.md).

#include <Eigen/Core>

#include "absl/status/status.h"

namespace dmask {

// The spec's camera for azimuth θ and elevation φ (degrees) at `distance`
// (bounding-sphere radii), looking at the origin. `inplane_deg` turns the
// camera about its forward axis: right' = cos ψ·right + sin ψ·up, so the image
// content turns clockwise for positive ψ.
struct CameraFrame {
  Eigen::Vector3d position;
  Eigen::Vector3d forward;
  Eigen::Vector3d up;
  Eigen::Vector3d right;  // forward × up

  static CameraFrame Spec(double azimuth_deg, double elevation_deg, double distance,
                          double inplane_deg = 0.0);
};

// Pinhole intrinsics in pixels; pixel (i, j) (column, row from the top)
// looks along forward + ((i+½−cx)/fx)·right + ((cy−(j+½))/fy)·up.
struct Intrinsics {
  int width = 256;
  int height = 256;
  double fx = 0, fy = 0, cx = 0, cy = 0;

  // Square pixels, principal point at the centre, vertical field of view.
  static Intrinsics FromVerticalFov(double fov_deg, int width, int height);
  absl::Status Check() const;
};

// Azimuth and elevation bins of the spec.
struct GridSpec {
  static constexpr int kMaxAzimuthBins = 360;
  static constexpr int kMaxElevationBins = 100;

  int azimuth_bins = 9;    // bin k centred at k·360/N; bin 0 wraps around 0°; 1..kMaxAzimuthBins
  int elevation_bins = 5;  // [0°, 100°) split evenly; 1..kMaxElevationBins

  int views() const { return azimuth_bins * elevation_bins; }
  // View index of (azimuth bin, elevation bin): azimuth-major.
  int ViewIndex(int azimuth_bin, int elevation_bin) const {
    return azimuth_bin * elevation_bins + elevation_bin;
  }
  double AzimuthCenter(int bin) const;
  double ElevationCenter(int bin) const;
  int AzimuthBin(double azimuth_deg) const;
  int ElevationBin(double elevation_deg) const;
  // The evaluation overlap o = (360/(N−1) − 360/N)/2 (0 for one bin).
  double AzimuthOverlap() const;
  // Whether `bin` counts as correct for a true azimuth: within half a bin
  // plus the overlap of its centre.
  bool AzimuthCorrect(double true_azimuth_deg, int bin) const;
  absl::Status Check() const;
};

// |a − b| between two azimuths (degrees) on the circle, in [0, 180].
double AzimuthDistance(double a_deg, double b_deg);
// The same azimuth in [0, 360) (360 itself when a tiny negative one rounds up).
double WrapAzimuth(double azimuth_deg);

// Angles (degrees) of the camera of a Pix3D annotation, x_cam = R·x_obj + t,
// by the spec's formulas (camera centre c = −Rᵀ·t).
struct ViewAngles {
  double azimuth_deg = 0;  // in [0, 360)
  double elevation_deg = 0;
  // ψ of CameraFrame::Spec, from R = R_inplane · R_view(θ, φ); in (−180, 180].
  double inplane_deg = 0;
};
ViewAngles AnglesFromExtrinsics(const Eigen::Matrix3d& rotation,
                                const Eigen::Vector3d& translation);

// Pix3D's camera coordinates: x to the left of the image, y up, z forward (the
// projection of Mesh R-CNN: u = cx − f·x/z, v = cy − f·y/z), so a camera at
// azimuth 0 and elevation 0 has R = I.
struct Extrinsics {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
};
Extrinsics ExtrinsicsFromCamera(const CameraFrame& camera);
// The inverse; `rotation` must be a rotation.
CameraFrame CameraFromExtrinsics(const Extrinsics& extrinsics);

// Pix3D's intrinsics: principal point (cx, cy) and one focal length f in
// pixels (the `K` = [f, cx, cy] of the Mesh R-CNN splits).
Intrinsics IntrinsicsFromPix3d(double focal_px, double cx, double cy, int width, int height);

}  // namespace dmask
