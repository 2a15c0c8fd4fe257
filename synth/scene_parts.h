#pragma once

// Internal to dmask_synth: the parts that both of the engine's products
// build their scenes from (synth.h's one-target photographs and walk.h's
// posed multi-view rooms): models ready for scenes, seeded draws, room
// surfaces and the camera's look. Not a public API.

#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <opencv2/core.hpp>
#include <random>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "renderer/library.h"
#include "renderer/mesh.h"
#include "renderer/raycaster.h"
#include "renderer/scene_renderer.h"

namespace dmask {

struct SynthDomain;

namespace internal {

// A model ready for scenes: normalized mesh with its materials, real size
// when the library knows it, and its own ray caster for the amodal mask.
struct ModelAsset {
  TriangleMesh mesh;
  std::vector<SceneMaterial> materials;
  double radius_cm = 0;         // bounding-sphere radius in centimetres; 0: unknown
  double footprint_radius = 1;  // max over vertices of hypot(x, z)
  Eigen::Vector3d box_min = -Eigen::Vector3d::Ones();  // the mesh's axis-aligned box
  Eigen::Vector3d box_max = Eigen::Vector3d::Ones();
  std::unique_ptr<RayCaster> caster;
  std::vector<std::shared_ptr<const cv::Mat3f>> textures;  // for room surfaces
};

// A model of a Pix3D category in one of the libraries, with the path its
// normalized mesh gets in a dataset.
struct EligibleModel {
  const Library* library = nullptr;
  ModelSource source;
  std::string dataset_path;  // model/{category}/{folder}/model.obj
};

// Opens `paths` (appearance import switched on) and lists their models of
// Pix3D categories, each with a dataset path unique among them.
absl::Status OpenEligibleModels(const std::vector<std::string>& paths,
                                const LibraryOptions& options,
                                std::vector<std::unique_ptr<Library>>* libraries,
                                std::vector<EligibleModel>* models);

absl::StatusOr<std::unique_ptr<ModelAsset>> LoadAsset(const EligibleModel& model);

// Loads models on first use and keeps them; a failure is kept too, so every
// image sees the same outcome. Thread safe.
class AssetCache {
 public:
  explicit AssetCache(const std::vector<EligibleModel>* models) : models_(models) {}
  absl::StatusOr<const ModelAsset*> Get(size_t index);

 private:
  struct Slot {
    std::once_flag once;
    std::unique_ptr<ModelAsset> asset;
    absl::Status status;
  };
  const std::vector<EligibleModel>* models_;
  std::mutex mutex_;
  std::map<size_t, Slot> slots_;
};

// Every texture of every model (in model order; a model that fails to load
// adds none), so every model is loaded up front (2.7 s for the two tuning
// catalogs): each room surface of each image draws its own from this pool.
// (A pool of six models' textures drawn once per dataset gave all of a
// dataset's rooms one to four textures, and networks trained on one dataset
// read pose from its rooms: bench/RESULTS.md, "One room texture per dataset".)
std::vector<std::shared_ptr<const cv::Mat3f>> RoomTextures(size_t model_count, AssetCache* assets);

// A photograph for walls (SynthOptions::wall_photos): its texture, as a
// model's textures are decoded, and the XXH3-128 of its bytes (hex). A file
// that cannot be read or decoded is an error naming it.
struct WallPhoto {
  std::shared_ptr<const cv::Mat3f> texture;
  std::string hash;
};
absl::StatusOr<WallPhoto> LoadWallPhoto(const std::string& path);

// Seeded draws: Mix(seed, value) is a well-mixed 64-bit hash.
uint64_t Mix(uint64_t seed, uint64_t value);
double Uniform(std::mt19937_64* random, double low, double high);
bool Chance(std::mt19937_64* random, double probability);

// A quad a-b-c-d (counter-clockwise) with texture coordinates in `tile` units.
void AddQuad(const Eigen::Vector3f& a, const Eigen::Vector3f& b, const Eigen::Vector3f& c,
             const Eigen::Vector3f& d, float tile, TriangleMesh* mesh);
// A linear colour of sRGB lightness in [low, high], each channel off by up
// to `saturation` of it.
Eigen::Vector3f RandomColour(std::mt19937_64* random, double lightness_low, double lightness_high,
                             double saturation);

// A room surface of `label`: a plain colour of sRGB lightness in [low, high],
// or, when `textured` and the pool holds any, one of `textures` a little dimmed.
SceneMesh RoomSurface(bool textured, double lightness_low, double lightness_high,
                      const std::vector<std::shared_ptr<const cv::Mat3f>>& textures, uint8_t label,
                      std::mt19937_64* random);
// A point light's colour, between warm and cool, its strength shared among `count` lights.
Eigen::Vector3f LightColour(int count, std::mt19937_64* random);

// Exposure, blur and noise of the domain on the rendered linear colour; the
// BGR photograph, and in `quality` the JPEG quality to write it with.
cv::Mat3b Photograph(const cv::Mat3f& colour, const SynthDomain& domain, std::mt19937_64* random,
                     int* quality);

}  // namespace internal
}  // namespace dmask
