#pragma once

// Posed multi-view scenes from the engine, for the labelling pipeline
// (scene/label.h) and its checks: rooms furnished with several models of
// Pix3D categories at their real sizes, photographed from a robot-like walk
// (camera positions on a grid at a fixed height, `orientations` headings at
// each, as the Active Vision Dataset samples homes), in either look of
// synth.h. Every image comes with its depth, its camera and, for every
// object it shows, the true pose; every scene with its objects' true 3D
// boxes in LabelCloud's format.
//
// Layout under the output folder (docs/labelling.md):
//   model/{category}/{folder}/model.obj       each model, normalized (spec frame)
//   scenes/{k}/images/{name}.jpg              the photographs
//   scenes/{k}/depth/{name}.png               16-bit depth along the camera axis, millimetres
//   scenes/{k}/instances/{name}.png           8-bit: object index + 1 where it shows, 0 elsewhere
//   scenes/{k}/sparse/cameras.txt, images.txt the cameras, as COLMAP's text model
//   scenes/{k}/labels/scene.json              the true boxes, LabelCloud's centroid format
//                                             (rotations in degrees, each box's model named)
//   scenes/{k}/scene.json                     the engine's own pose file, the objects, and
//                                             the truth per image and object ("views")
//   walk.json                                 the options, to resume or reproduce
// The world is z-up, in metres, the floor at z = 0. A scene is written whole
// (scene.json last): a rerun makes only the scenes that are missing.

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "renderer/library.h"
#include "synth/synth.h"

namespace dmask {

struct WalkOptions {
  // The limits Check() holds the fields to (and the flags read).
  static constexpr int kMaxScenes = 10'000;
  static constexpr int kMinSide = 32, kMaxSide = 4096;
  static constexpr double kMinFovDeg = 10, kMaxFovDeg = 150;
  static constexpr int kMaxObjects = 32;
  static constexpr double kMinGridStepM = 0.1, kMaxGridStepM = 5;
  static constexpr int kMaxOrientations = 360;
  static constexpr double kMinCameraHeightM = 0.1, kMaxCameraHeightM = 2.3;  // under any ceiling
  static constexpr double kMaxPitchDeg = 80;
  static constexpr int kMaxSupersampling = 8;

  std::vector<std::string> libraries;  // .sh3f catalogs, Pix3D roots, mesh folders
  std::string out;                     // output folder
  int scenes = 1;                      // rooms
  uint64_t seed = 1;
  SynthDomain domain;                   // the look: walls, light, camera effects
  std::vector<std::string> categories;  // Pix3D categories to furnish with; empty: all
  int width = 640, height = 480;        // pixels
  double vertical_fov_deg = 50;
  int min_objects = 3, max_objects = 6;  // per room
  double grid_step_m = 0.5;              // between camera positions
  int orientations = 12;                 // headings per position, evenly spaced
  double camera_height_m = 1.2;
  double camera_pitch_deg = -15;  // below the horizon when negative
  int supersampling = 1;          // n×n colour samples per pixel
  int jobs = 0;                   // 0: all cores
  bool progress = true;           // a progress bar when stderr is a terminal
  LibraryOptions library;         // appearance import is switched on

  absl::Status Check() const;
  // What the scenes depend on (not jobs or progress), kept in walk.json.
  nlohmann::json ToJson() const;
};

struct WalkSummary {
  int scenes = 0;            // in the folder now
  int rendered_scenes = 0;   // by this run
  int64_t images = 0;        // in all scenes
  int64_t object_views = 0;  // image-object pairs where the object shows
  int64_t models = 0;        // eligible models in the libraries
  std::vector<std::string> unusable_models;
  double seconds = 0;
};

absl::StatusOr<WalkSummary> RunWalk(const WalkOptions& options);

}  // namespace dmask
