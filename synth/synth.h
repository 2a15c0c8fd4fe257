#pragma once

// The synthetic data engine: Pix3D-style datasets rendered from CAD
// libraries. Each image shows one target model of a Pix3D category standing
// on the floor of a simple room (textured floor, walls and ceiling), with up
// to three other models around it that may hide part of it, lit by ambient
// light and point lights with shadows, seen by a camera drawn from real Pix3D
// cameras (CameraPrior), then made camera-like (blur, noise, JPEG).
//
// Layout under the output folder (docs/datasets.md):
//   img/{category}/{n}.jpg          the photograph
//   mask/{category}/{n}.png         visible mask of the target (Pix3D's mask)
//   amodal/{category}/{n}.png       the whole target, occluders ignored
//   predicted/{category}/{n}.png    the visible mask degraded like a detector's
//   normal/{category}/{n}.png       surface normals in camera coordinates
//   reshading/{category}/{n}.png    shading by a light at the camera, no albedo
//   depth/{category}/{n}.png        16-bit depth, depth_scale units
//   model/{category}/{folder}/model.obj   each model, normalized (spec frame)
//   pix3d.json                      the annotations (Pix3D fields and more)
//   splits/pix3d_s1_{train,test}.json  Mesh R-CNN splits by image
//   splits/pix3d_s2_{train,test}.json  ... by model: test models never train
//   synth.json                      the options, to resume or reproduce
//
// Every image is a function of the seed, its index and the options, so a
// dataset is the same for any --jobs and after any interruption: finished
// images are journaled (journal.jsonl) and a rerun does only the rest.

#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "renderer/library.h"

namespace dmask {

// How a dataset looks: two presets ("pix3d", "active-vision") make the two
// domains of the paper's transfer experiment; every field can be set alone.
// "active-vision-look" and "active-vision-scene" are the two halves of
// "active-vision" (light, walls and camera effects; cameras, clutter,
// truncation and predicted masks), each on top of "pix3d".
struct SynthDomain {
  std::string name = "pix3d";
  // Scene.
  int min_occluders = 0;
  int max_occluders = 3;
  double occluder_in_front = 0.4;  // chance that an occluder stands between camera and target
  double truncation = 0.15;        // chance that the camera is aimed so the border cuts the target
  double textured_walls = 0.3;     // chance of a textured (not plain) wall
  double wall_lightness_low = 0.55, wall_lightness_high = 0.95;  // plain wall colours
  // Light.
  int max_lights = 3;
  double ambient_low = 0.08, ambient_high = 0.25;
  double exposure_low = 0.55, exposure_high = 0.85;  // where the 95th brightness percentile lands
  // Camera.
  double elevation_scale = 1.0;  // multiplies the prior's elevations
  double fill_scale = 1.0;       // multiplies the prior's box fill
  double blur = 0.3;             // chance of a defocus blur
  double noise_max = 0.02;       // sensor noise sigma, up to this (sRGB units)
  int jpeg_quality_low = 75, jpeg_quality_high = 95;
  // Predicted masks: chances of light, medium, heavy (PredictedMaskLevels()).
  double predicted_light = 0.4, predicted_medium = 0.4;

  static absl::StatusOr<SynthDomain> Preset(const std::string& name);
  static const std::vector<std::string>& PresetNames();
  absl::Status Check() const;
  nlohmann::json ToJson() const;
};

struct SynthOptions {
  std::vector<std::string> libraries;  // .sh3f catalogs, Pix3D roots, mesh folders
  std::string out;                     // output folder
  int64_t images = 0;
  uint64_t seed = 1;
  int image_size = 256;  // the larger image side, in pixels
  bool square = false;   // square images instead of the camera table's aspect ratios
  SynthDomain domain;
  std::vector<std::string> categories;  // Pix3D categories to draw targets from; empty: all
  std::string camera_prior;             // TSV of CameraPrior; empty: the built-in table
  bool uniform_pose = false;            // azimuth and elevation uniform instead of Pix3D's
  int supersampling = 2;                // n×n colour samples per pixel
  double test_images = 0.25;            // S1: share of images in the test split
  double test_models = 0.25;            // S2: share of each category's models held out
  int jobs = 0;                         // 0: all cores
  bool progress = true;                 // a progress bar when stderr is a terminal
  LibraryOptions library;               // appearance import is switched on
  // Photographs (JPEG or PNG files) for walls. With some, an image's walls
  // show one of them by `photo_walls`' chance, instead of their colour or
  // texture, one photograph a wall's height high. The chance and the
  // photograph are drawn apart from every other draw, so a dataset with
  // photographs is the one without them but for its walls' pictures (its
  // masks, normals, re-shading and depth are the same files).
  std::vector<std::string> wall_photos;
  double photo_walls = 0.5;  // chance that an image's walls show a photograph, with some given

  absl::Status Check() const;
  // What the images depend on (not jobs or progress), kept in synth.json;
  // with wall photographs, RunSynth adds their names and content hashes
  // (`wall_photos`) and `photo_walls`.
  nlohmann::json ToJson() const;
};

struct SynthSummary {
  int64_t images = 0;    // in the dataset now
  int64_t rendered = 0;  // by this run (the rest were journaled before)
  std::map<std::string, int64_t> per_category;
  int64_t models = 0;                        // eligible models in the libraries
  std::vector<std::string> unusable_models;  // failed to load, with reasons
  double seconds = 0;
};

// Makes (or finishes) the dataset. Fails without writing when the options
// are bad, the libraries hold no model of a wanted category, a wall
// photograph cannot be read, or `out` holds a dataset made with other options
// (other wall photographs among them).
absl::StatusOr<SynthSummary> RunSynth(const SynthOptions& options);

}  // namespace dmask
