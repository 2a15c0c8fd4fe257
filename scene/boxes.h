#pragma once

// 3D boxes as the LabelCloud annotation tool writes them (its "centroid"
// label format: a JSON file per point cloud, {"folder", "filename", "path",
// "objects": [{"name", "centroid": {x, y, z}, "dimensions": {length, width,
// height}, "rotations": {x, y, z}}]}). A box's corners are
// centroid + Rz·Ry·Rx·(±length/2, ±width/2, ±height/2): length along the
// box's own x, height along its z, the rotations about x first, then y,
// then z. LabelCloud writes rotations in degrees (centroid_abs, its default)
// or in radians (centroid_rel); the reader is told which.
//
// dmask reads one more, optional, field per object: "model", the CAD model
// of the object (a mesh file; a relative path is relative to the label
// file's folder). LabelCloud ignores it.
//
// The object frame (the geometry spec's, Pix3D's: +y up, front toward −z)
// sits in a box so that the box's +x is the object's front (LabelCloud's
// orientation arrow) and its +z is up: BoxFromObject() below.

#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace dmask {

struct LabelledBox {
  std::string category;  // LabelCloud's "name"
  std::string model;     // the CAD model's path; empty: none given
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  Eigen::Vector3d dimensions = Eigen::Vector3d::Ones();  // length, width, height
  Eigen::Vector3d rotations_deg = Eigen::Vector3d::Zero();

  // Box axes to world: Rz·Ry·Rx.
  Eigen::Matrix3d Rotation() const;
  // In LabelCloud's order: bottom face (z = −h/2) then top face.
  std::array<Eigen::Vector3d, 8> Corners() const;
};

// The rotation taking object-frame coordinates to box coordinates: the
// object's front (−z) to the box's +x, its up (+y) to +z, so its +x (its
// right side, on the viewer's left in the front view) goes to −y. Its length is then the object's
// depth, its width the object's width, its height the object's height.
Eigen::Matrix3d BoxFromObject();

enum class RotationUnit { kDegrees, kRadians };

// Reads one LabelCloud label file. Errors name the file, the object and the
// field: a missing or non-number field, a dimension that is not positive,
// a NaN anywhere.
absl::StatusOr<std::vector<LabelledBox>> ReadLabelCloudFile(const std::string& path,
                                                            RotationUnit unit);

// LabelCloud's JSON for `boxes` over the point cloud `cloud_path`, rotations in
// degrees; each box's model is written as given.
std::string LabelCloudJson(const std::vector<LabelledBox>& boxes, const std::string& cloud_path);

}  // namespace dmask
