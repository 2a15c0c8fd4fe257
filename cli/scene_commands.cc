// dmask scene walk | fuse | label: posed multi-view scenes, their point
// clouds, and pose labels from 3D boxes annotated once per object.

#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "cli/commands.h"
#include "codec/image_io.h"
#include "scene/boxes.h"
#include "scene/fuse.h"
#include "scene/label.h"
#include "scene/label_sheet.h"
#include "scene/posed_images.h"
#include "synth/walk.h"
#include "util/args.h"
#include "util/flags.h"
#include "util/status.h"

namespace dmask {
namespace {

struct WalkState {
  WalkOptions options;
  bool json = false;
};

void BindWalk(Flags* flags, WalkState* state) {
  WalkOptions& options = state->options;
  flags
      ->Repeated("library", &options.libraries, "L",
                 ".sh3f catalog, Pix3D root or mesh folder (repeatable)")
      .Required()
      .String("out", &options.out, "DIR", "the scenes' folder")
      .Required()
      .Int("scenes", &options.scenes, 1, WalkOptions::kMaxScenes, "rooms, each one walk");
  BindSeed(flags, &options.seed, "the seed of every draw");
  BindDomain(flags, &options.domain,
             "pix3d or active-vision: the look of walls, light and camera (active-vision: darker, "
             "one harsh lamp, blur, noise, stronger JPEG)");
  flags
      ->Repeated("category", &options.categories, "C",
                 "furnish with this Pix3D category only (repeatable)")
      .Int("width", &options.width, WalkOptions::kMinSide, WalkOptions::kMaxSide,
           "image width in pixels")
      .Int("height", &options.height, WalkOptions::kMinSide, WalkOptions::kMaxSide,
           "image height in pixels")
      .Double("fov", &options.vertical_fov_deg, WalkOptions::kMinFovDeg, WalkOptions::kMaxFovDeg,
              "vertical field of view")
      .Metavar("DEG")
      .Int("min-objects", &options.min_objects, 1, WalkOptions::kMaxObjects,
           "furniture per room, at least")
      .Int("max-objects", &options.max_objects, 1, WalkOptions::kMaxObjects,
           "furniture per room, at most")
      .Double("grid-step", &options.grid_step_m, WalkOptions::kMinGridStepM,
              WalkOptions::kMaxGridStepM, "metres between camera positions")
      .Metavar("M")
      .Int("orientations", &options.orientations, 1, WalkOptions::kMaxOrientations,
           "headings at each position")
      .Double("camera-height", &options.camera_height_m, WalkOptions::kMinCameraHeightM,
              WalkOptions::kMaxCameraHeightM, "metres above the floor")
      .Metavar("M")
      .Double("camera-pitch", &options.camera_pitch_deg, -WalkOptions::kMaxPitchDeg,
              WalkOptions::kMaxPitchDeg, "degrees above the horizon (negative: looking down)")
      .Metavar("DEG")
      .Int("supersampling", &options.supersampling, 1, WalkOptions::kMaxSupersampling,
           "N x N colour samples per pixel");
  BindJobs(flags, &options.jobs, "threads");
  BindImport(flags, "skip", &options.library.import);
  flags->Switch("json", &state->json, "print the summary as JSON");
}

absl::Status RunWalkCommand(const Args&, WalkState& state) {
  DMASK_RETURN_IF_ERROR(CheckedOptions(state.options.library.import));
  DMASK_RETURN_IF_ERROR(CheckedOptions(state.options));
  DMASK_ASSIGN_OR_RETURN(const WalkSummary summary, RunWalk(state.options));
  if (state.json) {
    PrintJson({{"out", state.options.out},
               {"scenes", summary.scenes},
               {"rendered_scenes", summary.rendered_scenes},
               {"images", summary.images},
               {"object_views", summary.object_views},
               {"models", summary.models},
               {"unusable_models", summary.unusable_models},
               {"seconds", summary.seconds}});
  } else {
    std::cout << state.options.out << ": " << summary.scenes << " scenes ("
              << summary.rendered_scenes << " made now), " << summary.images << " images, "
              << summary.object_views << " object views, in "
              << absl::StrFormat("%.1f", summary.seconds) << " s\n";
    for (const std::string& reason : summary.unusable_models) {
      std::cout << "  left out: " << reason << "\n";
    }
  }
  return absl::OkStatus();
}

// --poses, --images and --depth, shared by fuse and label.
struct PoseInput {
  std::vector<std::string> poses, images, depth;
  PoseReadOptions read;
};

void BindPoseInput(Flags* flags, PoseInput* input, bool repeated) {
  const std::string more = repeated ? " (repeatable: one per scene, in --boxes' order)" : "";
  flags
      ->Repeated(
          "poses", &input->poses, "P",
          "a COLMAP text model's folder (cameras.txt, images.txt) or an engine scene.json" + more)
      .Required()
      .Repeated("images", &input->images, "DIR",
                "COLMAP: where image names resolve (default: the project's images/)" + more)
      .Repeated("depth", &input->depth, "DIR",
                "COLMAP: the depth PNGs, named as the images (default: the sibling depth/)" + more)
      .Double("depth-scale", &input->read.depth_scale, PoseReadOptions::kMinDepthScale,
              PoseReadOptions::kMaxDepthScale, "COLMAP: metres per depth unit (0.001: millimetres)")
      .Metavar("M");
}

absl::StatusOr<std::vector<PosedImageSet>> ReadPoseInput(const PoseInput& input) {
  for (const auto* list : {&input.images, &input.depth}) {
    if (!list->empty() && list->size() != input.poses.size()) {
      return UsageError(absl::StrCat("--images and --depth, when given, come once per --poses (",
                                     input.poses.size(), "), got ", list->size()));
    }
  }
  std::vector<PosedImageSet> sets;
  for (size_t k = 0; k < input.poses.size(); ++k) {
    PoseReadOptions read = input.read;
    if (!input.images.empty()) read.images_dir = input.images[k];
    if (!input.depth.empty()) read.depth_dir = input.depth[k];
    DMASK_ASSIGN_OR_RETURN(PosedImageSet set, ReadPosedImages(input.poses[k], read));
    sets.push_back(std::move(set));
  }
  return sets;
}

struct FuseState {
  PoseInput input;
  FuseOptions options;
  std::string out;
  bool json = false;
};

void BindFuse(Flags* flags, FuseState* state) {
  BindPoseInput(flags, &state->input, false);
  flags->String("out", &state->out, "PLY", "the point cloud")
      .Required()
      .Double("voxel", &state->options.voxel_m, FuseOptions::kMinVoxelM, FuseOptions::kMaxVoxelM,
              "voxel edge in metres")
      .Metavar("M")
      .Double("max-depth", &state->options.max_depth_m, 0.01, FuseOptions::kMaxDepthM,
              "drop farther readings")
      .Metavar("M")
      .Int("stride", &state->options.stride, 1, FuseOptions::kMaxStride,
           "every N-th pixel each way")
      .Int64("max-voxels", &state->options.max_voxels, 1, int64_t{1} << 40,
             "fail past this many voxels");
  BindJobs(flags, &state->options.jobs, "threads");
  flags->Switch("json", &state->json, "print the summary as JSON");
}

absl::Status RunFuseCommand(const Args&, FuseState& state) {
  if (state.input.poses.size() != 1) return UsageError("fuse takes one --poses");
  DMASK_ASSIGN_OR_RETURN(const std::vector<PosedImageSet> sets, ReadPoseInput(state.input));
  DMASK_ASSIGN_OR_RETURN(const FuseSummary summary,
                         FusePointCloud(sets[0], state.options, state.out));
  if (state.json) {
    PrintJson({{"out", state.out},
               {"images", summary.images},
               {"depth_readings", summary.depth_readings},
               {"points", summary.points},
               {"seconds", summary.seconds}});
  } else {
    std::cout << state.out << ": " << summary.points << " points from " << summary.images
              << " images (" << summary.depth_readings << " depth readings) in "
              << absl::StrFormat("%.1f", summary.seconds) << " s\n";
  }
  return absl::OkStatus();
}

struct LabelState {
  PoseInput input;
  std::vector<std::string> boxes, names;
  bool radians = false;
  std::string sheet;
  LabelOptions options;
  bool json = false;
};

void BindLabel(Flags* flags, LabelState* state) {
  LabelOptions& options = state->options;
  flags
      ->Repeated("boxes", &state->boxes, "JSON",
                 "a LabelCloud label file (centroid format) of one scene (repeatable)")
      .Required()
      .Switch("radians", &state->radians,
              "the rotations are in radians (LabelCloud's centroid_rel), not degrees");
  BindPoseInput(flags, &state->input, true);
  flags->String("out", &options.out, "DIR", "the labelled dataset's folder")
      .Required()
      .Repeated("name", &state->names, "N", "each scene's name in the records (repeatable)")
      .Default("scene0, scene1, ...")
      .Double("near", &options.near_m, 1e-4, LabelOptions::kMaxNearM,
              "a corner nearer the camera: behind it")
      .Metavar("M")
      .Double("max-truncation", &options.max_truncation, 0, 1,
              "skip boxes with more of their projection outside the image")
      .Metavar("F")
      .Int("min-box", &options.min_box_pixels, 1, LabelOptions::kMaxBoxPixels,
           "skip boxes whose clipped projection is narrower (pixels)")
      .Int("min-visible", &options.min_visible_pixels, 1, LabelOptions::kMaxVisiblePixels,
           "skip objects with fewer visible pixels")
      .Double("max-occlusion", &options.max_occlusion, 0, 1,
              "skip objects with more of their silhouette hidden")
      .Metavar("F")
      .Double("depth-tolerance", &options.depth_tolerance_m, 0, LabelOptions::kMaxDepthToleranceM,
              "a depth reading this much nearer (plus 1 %) than the model hides it")
      .Metavar("M")
      .Double("test-images", &options.test_images, 0, 1, "s1: share of images in test")
      .Metavar("F")
      .Double("test-models", &options.test_models, 0, 1,
              "s2: share of each category's models held out")
      .Metavar("F");
  BindSeed(flags, &options.seed, "the seed of the splits");
  BindJobs(flags, &options.jobs, "threads");
  BindImport(flags, "refuse", &options.import);
  flags
      ->String("sheet", &state->sheet, "PNG",
               "also draw 12 labels spread over the dataset (mask tinted, box edges, front face "
               "in red)")
      .Switch("json", &state->json, "print the summary as JSON");
}

absl::Status RunLabelCommand(const Args&, LabelState& state) {
  if (state.boxes.size() != state.input.poses.size()) {
    return UsageError(absl::StrCat("--boxes and --poses come in pairs, one per scene; got ",
                                   state.boxes.size(), " and ", state.input.poses.size()));
  }
  if (!state.names.empty() && state.names.size() != state.boxes.size()) {
    return UsageError("--name, when given, comes once per scene");
  }
  DMASK_RETURN_IF_ERROR(CheckedOptions(state.options));
  DMASK_ASSIGN_OR_RETURN(std::vector<PosedImageSet> sets, ReadPoseInput(state.input));
  std::vector<LabelScene> scenes;
  for (size_t k = 0; k < sets.size(); ++k) {
    LabelScene scene;
    scene.name = state.names.empty() ? absl::StrCat("scene", k) : state.names[k];
    scene.images = std::move(sets[k]);
    DMASK_ASSIGN_OR_RETURN(
        scene.boxes, ReadLabelCloudFile(state.boxes[k], state.radians ? RotationUnit::kRadians
                                                                      : RotationUnit::kDegrees));
    scenes.push_back(std::move(scene));
  }
  DMASK_ASSIGN_OR_RETURN(const LabelSummary summary, RunLabel(scenes, state.options));
  if (!state.sheet.empty() && summary.labelled > 0) {
    DMASK_ASSIGN_OR_RETURN(const cv::Mat3b sheet, LabelContactSheet(state.options.out, 12, 4, 240));
    DMASK_RETURN_IF_ERROR(WriteImage(state.sheet, sheet));
  }
  const nlohmann::json skipped = {{"behind_camera", summary.behind_camera},
                                  {"outside_image", summary.outside_image},
                                  {"too_truncated", summary.too_truncated},
                                  {"too_small", summary.too_small},
                                  {"hidden", summary.hidden}};
  if (state.json) {
    PrintJson({{"out", state.options.out},
               {"pairs", summary.pairs},
               {"labelled", summary.labelled},
               {"skipped", skipped},
               {"occlusion_unknown", summary.occlusion_unknown},
               {"epnp_deviation_deg",
                {{"median", summary.epnp_median_deg}, {"max", summary.epnp_max_deg}}},
               {"seconds", summary.seconds}});
  } else {
    std::cout << state.options.out << ": " << summary.labelled << " labels from " << summary.pairs
              << " image-box pairs in " << absl::StrFormat("%.1f", summary.seconds)
              << " s; skipped: " << skipped.dump() << "; EPnP strays "
              << absl::StrFormat("%.2g", summary.epnp_median_deg) << " deg (median), "
              << absl::StrFormat("%.2g", summary.epnp_max_deg) << " (max) from the direct pose\n";
  }
  return absl::OkStatus();
}

}  // namespace

std::vector<NamedCommand> SceneCommands() {
  return {
      {"scene walk",
       BoundCommand<WalkState>(
           "dmask scene walk --library L [--library L ...] --out DIR [--scenes N] [--json]",
           "Renders posed multi-view scenes: rooms furnished with models of Pix3D categories at\n"
           "their real sizes, photographed from camera positions on a grid at a fixed height,\n"
           "--orientations headings each (as the Active Vision Dataset samples homes), with\n"
           "depth, instance masks, COLMAP cameras, the engine's scene.json (with the true pose\n"
           "of every object in every image) and the true boxes in LabelCloud's format; see\n"
           "docs/labelling.md. A rerun makes only the missing scenes.\n",
           BindWalk, RunWalkCommand)},
      {"scene fuse",
       BoundCommand<FuseState>(
           "dmask scene fuse --poses P --out PLY [--voxel 0.02] [--json]",
           "Fuses a scene's posed depth images into one coloured point cloud (binary PLY, world\n"
           "metres), voxel-averaged: the cloud to annotate 3D boxes in with LabelCloud.\n",
           BindFuse, RunFuseCommand)},
      {"scene label",
       BoundCommand<LabelState>(
           "dmask scene label --boxes JSON --poses P [--boxes JSON --poses P ...] --out DIR "
           "[--json]",
           "Labels every image of each scene from its 3D boxes (LabelCloud's centroid format,\n"
           "one annotation per object): corners projected, EPnP for the pose (checked against the\n"
           "pose composed from the two transforms), the CAD model (or the box) rendered for the\n"
           "mask and checked against the depth image for occlusion, skip rules counted. Writes a\n"
           "Pix3D-style dataset (pix3d.json, Mesh R-CNN splits) that features, eval and the\n"
           "retrieval tools read unchanged; see docs/labelling.md.\n",
           BindLabel, RunLabelCommand)},
  };
}

}  // namespace dmask
