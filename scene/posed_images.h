#pragma once

// Posed images of a scene: photographs (and depth images) with each camera's
// intrinsics and world-to-camera pose, the input of `dmask scene fuse` and
// `dmask scene label`. Two formats are read:
//  - COLMAP's text model: a folder holding cameras.txt and images.txt
//    (PINHOLE or SIMPLE_PINHOLE cameras; a distorting model is refused).
//    NAME resolves under the images folder, its depth image is the same
//    name with .png under the depth folder.
//  - The engine's own: a JSON file (`dmask synth --walk` writes scene.json)
//    whose "images" list holds name, image, depth (paths relative to the
//    file's folder), width, height, fx, fy, cx, cy, rotation and translation.
// The camera is COLMAP's (x right, y down, z forward; x_cam = R·x_world + t),
// pixels as renderer/camera.h has them (the top-left corner at (0, 0)).

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "renderer/camera.h"

namespace dmask {

struct PosedImage {
  std::string name;        // as the pose file names it
  std::string image_path;  // the photograph, as a path to open
  std::string depth_path;  // its depth image (16-bit PNG); empty: none
  Intrinsics intrinsics;
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  // world to camera (COLMAP's camera)
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Eigen::Vector3d Centre() const { return -rotation.transpose() * translation; }
  // The renderer's camera frame of this pose, in world coordinates.
  CameraFrame Frame() const;
  // COLMAP's pose of a renderer camera frame.
  static PosedImage FromFrame(const CameraFrame& frame);
};

struct PosedImageSet {
  std::vector<PosedImage> images;
  double depth_scale = 0.001;  // metres per depth-image unit (millimetres)
};

struct PoseReadOptions {
  static constexpr double kMinDepthScale = 1e-6, kMaxDepthScale = 10;  // metres per unit

  // COLMAP: where NAME resolves; empty: the folder beside the model's named
  // images/ (COLMAP's project layout), or the model's own parent for a flat one.
  std::string images_dir;
  // COLMAP: the depth images; empty: the sibling depth/ folder when there is
  // one, else none.
  std::string depth_dir;
  double depth_scale = 0.001;  // COLMAP: metres per depth unit; the engine's file says its own

  absl::Status Check() const;
};

// Reads `path`: a COLMAP text model's folder (or its images.txt), or an
// engine JSON file. Every image and depth file named must exist; poses must
// be finite rotations; errors name the file, the line or image, the field.
absl::StatusOr<PosedImageSet> ReadPosedImages(const std::string& path,
                                              const PoseReadOptions& options = {});

// Writes cameras.txt and images.txt (one PINHOLE camera per distinct
// intrinsics) into `folder`; NAME is each image's name.
absl::Status WriteColmapText(const PosedImageSet& set, const std::string& folder);

// The engine's "images" list and depth scale, paths relative to the folder
// the JSON file will be in (`base`).
nlohmann::json PosedImagesJson(const PosedImageSet& set, const std::string& base);

}  // namespace dmask
