#pragma once

// The multi-view labelling pipeline of the paper's Active Vision benchmark:
// 3D boxes annotated once per object in a scene's point cloud (boxes.h),
// and posed images of the scene (posed_images.h) → the object's pose in
// every image that sees it, as a Pix3D-style dataset that every dmask tool
// reads unchanged (pix3d.json and Mesh R-CNN splits).
//
// For each image and box:
//  1. the box's 8 corners go into the camera; a corner nearer than
//     `near_m` to the camera's plane skips the pair ("behind the camera");
//  2. they are projected; the projected box is clipped to the image, and
//     the share of it outside is its truncation (over `max_truncation`:
//     skipped "too truncated"; all outside: "outside the image");
//  3. EPnP (OpenCV) between the projected corners and the box's corners in
//     the object frame gives the pose, written as Pix3D's rot_mat /
//     trans_mat; the pose composed directly from the box's and the camera's
//     transforms is computed beside it, and how far EPnP strays from it (in
//     degrees) is recorded and summed up;
//  4. the object's CAD model (the box itself, as a cuboid, when none is
//     given) is rendered at that pose; pixels where the depth image reads
//     nearer than the model (by `depth_tolerance_m` plus 1 % of the depth)
//     are hidden. The visible part is the mask, the hidden share the
//     occlusion (over `max_occlusion`: skipped "hidden"); a clipped box or
//     a visible mask too small skips "too small".
// Scale: trans_mat is in the normalized model's units (bounding-sphere
// radii), as in Pix3D-style dmask datasets; the box's size in the model's
// units gives it (or, with no model, half the box's diagonal).

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "renderer/mesh_io.h"
#include "scene/boxes.h"
#include "scene/posed_images.h"

namespace dmask {

// One scene: its posed images and its boxes; `name` prefixes its records.
struct LabelScene {
  std::string name;
  PosedImageSet images;
  std::vector<LabelledBox> boxes;
};

struct LabelOptions {
  // The limits Check() holds the fields to (and the flags read).
  static constexpr double kMaxNearM = 100, kMaxDepthToleranceM = 10;
  static constexpr int kMaxBoxPixels = 100'000, kMaxVisiblePixels = 100'000'000;

  std::string out;               // the dataset's folder
  double near_m = 0.05;          // a corner nearer the camera's plane: behind it
  double max_truncation = 0.5;   // share of the projected box outside the image
  int min_box_pixels = 16;       // shorter side of the clipped projected box
  int min_visible_pixels = 100;  // pixels of the visible mask
  double max_occlusion = 0.9;    // hidden share of the rendered silhouette
  double depth_tolerance_m = 0.03;
  double test_images = 0.25;  // s1: share of images (all their boxes) in test
  double test_models = 0.25;  // s2: share of each category's models held out
  uint64_t seed = 1;          // of the splits
  int jobs = 0;               // 0: all cores
  bool progress = true;       // a progress bar when stderr is a terminal
  MeshImportOptions import;   // for the CAD models

  absl::Status Check() const;
};

struct LabelSummary {
  int64_t pairs = 0;     // image-box pairs looked at
  int64_t labelled = 0;  // records written
  int64_t behind_camera = 0, outside_image = 0, too_truncated = 0, too_small = 0, hidden = 0;
  int64_t occlusion_unknown = 0;  // labelled without a depth image
  // How far EPnP's rotation strays from the directly composed one, degrees.
  double epnp_median_deg = 0, epnp_max_deg = 0;
  double seconds = 0;
};

// Labels every scene into `options.out` (replacing what an earlier run
// wrote there). Fails before writing anything when a box names a category
// that is not Pix3D's or a model that does not import.
absl::StatusOr<LabelSummary> RunLabel(const std::vector<LabelScene>& scenes,
                                      const LabelOptions& options);

}  // namespace dmask
