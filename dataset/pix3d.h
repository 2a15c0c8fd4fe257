#pragma once

// Pix3D annotations: the dataset's own pix3d.json (a list of records with
// img, mask, model, category, rot_mat, trans_mat, ...) and the Mesh R-CNN
// split files (COCO-style images / annotations / categories, the mask path in
// `segmentation`), such as ../shared/pix3d/pix3d_s1_test.json. The format is
// recognised from the top-level JSON value. Paths stay as written, relative
// to the dataset root.

#include <Eigen/Core>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "renderer/camera.h"

namespace dmask {

struct Pix3dSample {
  std::string image;                                       // "img/chair/0001.png"
  std::string mask;                                        // "mask/chair/0001.png"
  std::string model;                                       // "model/chair/IKEA_X/model.obj"
  std::string category;                                    // "chair"
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();  // x_cam = R·x_obj + t
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();
  ViewAngles angles;  // by the spec's formulas from rotation and translation
  bool truncated = false;
  bool occluded = false;
  bool slightly_occluded = false;
};

// Reads either format; an error names the file and the record and field at
// fault.
absl::StatusOr<std::vector<Pix3dSample>> ReadPix3dAnnotations(const std::string& path);
// The same, from the file's text; `path` names it in errors.
absl::StatusOr<std::vector<Pix3dSample>> ParsePix3dAnnotations(const std::string& text,
                                                               const std::string& path);

}  // namespace dmask
