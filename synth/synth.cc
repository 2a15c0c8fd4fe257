#include "synth/synth.h"

#include <fcntl.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <memory>
#include <mutex>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <set>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "codec/image_io.h"
#include "dataset/mask_degradation.h"
#include "dataset/pix3d.h"
#include "renderer/category_map.h"
#include "renderer/mesh_io.h"
#include "renderer/raycaster.h"
#include "renderer/scene_renderer.h"
#include "synth/camera_prior.h"
#include "synth/scene_parts.h"
#include "util/file.h"
#include "util/hash.h"
#include "util/parallel.h"
#include "util/status.h"

namespace dmask {
namespace {

using internal::AddQuad;
using internal::AssetCache;
using internal::Chance;
using internal::EligibleModel;
using internal::Mix;
using internal::ModelAsset;
using internal::Uniform;

using Json = nlohmann::json;
constexpr double kDegrees = M_PI / 180.0;
constexpr uint8_t kRoomLabel = 0, kTargetLabel = 1, kFirstOccluderLabel = 2;
constexpr double kDepthScale = 0.001;  // depth PNG units, in target bounding-sphere radii
constexpr int kMaxAttempts = 20;       // scenes redrawn when the target is hardly visible

struct Placement {
  size_t model = 0;
  double scale = 1;
  double yaw_deg = 0;
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
};

TriangleMesh Transformed(const ModelAsset& asset, const Placement& placement) {
  TriangleMesh mesh = asset.mesh;
  const Eigen::Matrix3f rotation =
      Eigen::AngleAxisf(static_cast<float>(placement.yaw_deg * kDegrees), Eigen::Vector3f::UnitY())
          .toRotationMatrix();
  for (Eigen::Vector3f& vertex : mesh.vertices) {
    vertex = static_cast<float>(placement.scale) * (rotation * vertex) +
             placement.position.cast<float>();
  }
  return mesh;
}

// Turns `camera` (about its centre) so that the world origin, now on its
// axis, shows at pixel offset (dx, dy) from the image centre.
CameraFrame AimOffCentre(const CameraFrame& camera, double dx, double dy, double focal) {
  const Eigen::Vector3d through_pixel =
      (camera.forward + (dx / focal) * camera.right - (dy / focal) * camera.up).normalized();
  const Eigen::Quaterniond turn = Eigen::Quaterniond::FromTwoVectors(through_pixel, camera.forward);
  CameraFrame turned = camera;
  turned.forward = (turn * camera.forward).normalized();
  turned.right = (turn * camera.right).normalized();
  turned.up = (turn * camera.up).normalized();
  return turned;
}

// Projected box of `mesh` in pixels: (x0, y0, x1, y1); vertices behind the
// camera are skipped.
std::array<double, 4> ProjectedBox(const TriangleMesh& mesh, const CameraFrame& camera,
                                   const Intrinsics& intrinsics) {
  std::array<double, 4> box = {1e18, 1e18, -1e18, -1e18};
  for (const Eigen::Vector3f& vertex : mesh.vertices) {
    const Eigen::Vector3d p = vertex.cast<double>() - camera.position;
    const double z = p.dot(camera.forward);
    if (z <= 1e-6) continue;
    const double u = intrinsics.cx + intrinsics.fx * p.dot(camera.right) / z;
    const double v = intrinsics.cy - intrinsics.fy * p.dot(camera.up) / z;
    box = {std::min(box[0], u), std::min(box[1], v), std::max(box[2], u), std::max(box[3], v)};
  }
  return box;
}

// ---- Output -------------------------------------------------------------------

struct ImagePaths {
  std::string image, mask, amodal, predicted, normal, reshading, depth;
};

ImagePaths PathsFor(const std::string& category, int64_t index) {
  const std::string name = absl::StrFormat("%06d", index);
  const std::string tail = absl::StrCat("/", category, "/", name);
  return {"img" + tail + ".jpg",       "mask" + tail + ".png",   "amodal" + tail + ".png",
          "predicted" + tail + ".png", "normal" + tail + ".png", "reshading" + tail + ".png",
          "depth" + tail + ".png"};
}

Json MatrixJson(const Eigen::Matrix3d& m) {
  return Json::array({Json::array({m(0, 0), m(0, 1), m(0, 2)}),
                      Json::array({m(1, 0), m(1, 1), m(1, 2)}),
                      Json::array({m(2, 0), m(2, 1), m(2, 2)})});
}

// The proxy tasks' targets of a rendered scene: normals (BGR, 0 where
// nothing was hit), re-shading and depth (in kDepthScale units).
struct ProxyTargets {
  cv::Mat3b normals;
  cv::Mat1b reshading;
  cv::Mat1w depth;
};

ProxyTargets ProxyTargetsOf(const ShadedImages& shaded) {
  const int height = shaded.labels.rows, width = shaded.labels.cols;
  ProxyTargets targets{cv::Mat3b(height, width), cv::Mat1b(height, width),
                       cv::Mat1w(height, width)};
  for (int r = 0; r < height; ++r) {
    for (int c = 0; c < width; ++c) {
      const cv::Vec3f n = shaded.normals(r, c);
      const bool hit = shaded.labels(r, c) != ShadedImages::kNoHit;
      for (int k = 0; k < 3; ++k) {
        targets.normals(r, c)[2 - k] =
            hit ? cv::saturate_cast<uint8_t>(127.5f * (n[k] + 1.0f)) : uint8_t{0};
      }
      targets.reshading(r, c) = cv::saturate_cast<uint8_t>(255.0f * shaded.reshading(r, c));
      targets.depth(r, c) = cv::saturate_cast<uint16_t>(shaded.depth(r, c) / kDepthScale + 0.5);
    }
  }
  return targets;
}

// ---- The engine -----------------------------------------------------------------

class Engine {
 public:
  Engine(const SynthOptions& options, const CameraPrior* prior)
      : options_(options), prior_(prior) {}

  absl::Status Prepare(SynthSummary* summary);
  // Renders image `index` and writes its files; returns its record.
  absl::StatusOr<Json> Make(int64_t index);
  const std::vector<EligibleModel>& models() const { return models_; }
  std::vector<std::string> UnusableModels();
  bool IsTestModel(const std::string& dataset_path) const {
    return test_models_.count(dataset_path) > 0;
  }
  // The wall photographs, for synth.json: [{"name", "xxh3"}] in the options' order.
  const Json& wall_photo_record() const { return wall_photo_record_; }

 private:
  absl::StatusOr<Json> Attempt(int64_t index, std::mt19937_64* random, bool* retry);
  // The steps of Attempt(), in the order they draw from `random`: that order
  // fixes every image of a seed.
  struct Shot {  // the camera, aimed at the target, and its image
    Intrinsics intrinsics;
    CameraFrame camera;
    int width = 0, height = 0;
    double focal = 0;  // pixels
  };
  // The prior's angles, a focal length from its field of view, a distance at
  // which the target fills the prior's share of the image, aimed off centre
  // (or past the border, by the domain's truncation chance); nullopt when
  // the camera would be under the floor.
  std::optional<Shot> FrameTarget(const CameraRow& draw, const ModelAsset& target, double floor_y,
                                  std::mt19937_64* random) const;
  struct Room {  // floor, walls and ceiling around target and camera
    std::vector<SceneMesh> meshes;
    double half = 0, ceiling = 0;
    Eigen::Vector2d shift;                     // of the room's centre from the target's
    float lx0 = 0, lx1 = 0, lz0 = 0, lz1 = 0;  // the floor's extent
  };
  Room BuildRoom(const ModelAsset& target, const CameraFrame& camera, double floor_y,
                 std::mt19937_64* random) const;
  // Other furniture on the floor, not overlapping the target or the camera,
  // added to the room's meshes; returns their ids.
  Json PlaceOccluders(size_t target_index, const ModelAsset& target, const CameraFrame& camera,
                      double floor_y, Room* room, std::mt19937_64* random);
  std::vector<PointLight> PlaceLights(const Room& room, double floor_y,
                                      std::mt19937_64* random) const;
  absl::Status EnsureModelFile(size_t model, const ModelAsset& asset);
  size_t PickModel(const std::string& category, std::mt19937_64* random) const;

  const SynthOptions& options_;
  const CameraPrior* prior_;
  std::vector<std::unique_ptr<Library>> libraries_;
  std::vector<EligibleModel> models_;
  std::map<std::string, std::vector<size_t>> by_category_;
  std::vector<std::string> categories_;  // those with models, wanted
  std::set<std::string> test_models_;    // dataset paths held out in S2
  std::unique_ptr<AssetCache> assets_;
  std::vector<std::shared_ptr<const cv::Mat3f>> room_textures_;
  std::vector<std::shared_ptr<const cv::Mat3f>> wall_photos_;
  Json wall_photo_record_ = Json::array();
  std::mutex model_files_mutex_;
  std::set<size_t> model_files_written_;
  std::mutex unusable_mutex_;
  std::map<size_t, std::string> unusable_;
};

absl::Status Engine::Prepare(SynthSummary* summary) {
  DMASK_RETURN_IF_ERROR(
      internal::OpenEligibleModels(options_.libraries, options_.library, &libraries_, &models_));
  for (size_t i = 0; i < models_.size(); ++i) {
    const std::string& category = models_[i].source.category;
    if (options_.categories.empty() ||
        std::count(options_.categories.begin(), options_.categories.end(), category) > 0) {
      by_category_[category].push_back(i);
    }
  }
  if (by_category_.empty()) {
    std::string libraries;
    for (const std::string& path : options_.libraries) {
      absl::StrAppend(&libraries, libraries.empty() ? "" : ", ", path);
    }
    return absl::InvalidArgumentError(
        absl::StrCat("the libraries (", libraries, ") hold no model of ",
                     options_.categories.empty() ? std::string("a Pix3D category")
                                                 : absl::StrCat("the categories asked for")));
  }
  for (const auto& [category, members] : by_category_) categories_.push_back(category);
  // S2: per category, the models with the lowest seeded hashes are held out
  // (at least one on each side when there are two or more).
  for (const auto& [category, members] : by_category_) {
    std::vector<std::pair<uint64_t, std::string>> ranked;
    for (const size_t m : members) {
      const std::string& id = models_[m].source.id;
      ranked.emplace_back(Mix(options_.seed, Checksum64(id.data(), id.size())),
                          models_[m].dataset_path);
    }
    std::sort(ranked.begin(), ranked.end());
    size_t held_out = static_cast<size_t>(std::lround(options_.test_models * ranked.size()));
    if (ranked.size() >= 2) held_out = std::clamp<size_t>(held_out, 1, ranked.size() - 1);
    for (size_t k = 0; k < held_out && k < ranked.size(); ++k)
      test_models_.insert(ranked[k].second);
  }
  summary->models = static_cast<int64_t>(models_.size());
  assets_ = std::make_unique<AssetCache>(&models_);
  room_textures_ = internal::RoomTextures(models_.size(), assets_.get());
  for (const std::string& path : options_.wall_photos) {
    DMASK_ASSIGN_OR_RETURN(internal::WallPhoto photo, internal::LoadWallPhoto(path));
    wall_photos_.push_back(std::move(photo.texture));
    wall_photo_record_.push_back(
        {{"name", path.substr(path.rfind('/') + 1)}, {"xxh3", std::move(photo.hash)}});
  }
  return absl::OkStatus();
}

std::vector<std::string> Engine::UnusableModels() {
  std::lock_guard<std::mutex> lock(unusable_mutex_);
  std::vector<std::string> out;
  for (const auto& [model, reason] : unusable_) out.push_back(reason);
  return out;
}

size_t Engine::PickModel(const std::string& category, std::mt19937_64* random) const {
  const std::vector<size_t>& members = by_category_.at(category);
  return members[std::uniform_int_distribution<size_t>(0, members.size() - 1)(*random)];
}

absl::Status Engine::EnsureModelFile(size_t model, const ModelAsset& asset) {
  std::lock_guard<std::mutex> lock(model_files_mutex_);
  if (model_files_written_.count(model) > 0) return absl::OkStatus();
  const std::string path = options_.out + "/" + models_[model].dataset_path;
  DMASK_RETURN_IF_ERROR(MakeDirectories(path.substr(0, path.rfind('/'))));
  DMASK_RETURN_IF_ERROR(WriteObjFile(asset.mesh, path));
  model_files_written_.insert(model);
  return absl::OkStatus();
}

absl::StatusOr<Json> Engine::Make(int64_t index) {
  std::mt19937_64 random(Mix(options_.seed, static_cast<uint64_t>(index) + 1));
  for (int attempt = 0; attempt < kMaxAttempts; ++attempt) {
    bool retry = false;
    absl::StatusOr<Json> record = Attempt(index, &random, &retry);
    if (!record.ok() || !retry) return record;
  }
  return absl::InternalError(absl::StrCat("image ", index, ": no usable scene in ", kMaxAttempts,
                                          " attempts (the target was always hidden)"));
}

std::optional<Engine::Shot> Engine::FrameTarget(const CameraRow& draw, const ModelAsset& target,
                                                double floor_y, std::mt19937_64* random) const {
  const SynthDomain& domain = options_.domain;
  // Camera: the prior's angles, a focal length from its field of view, a
  // distance at which the target fills the prior's share of the image.
  // The image: --size across its larger side, the table's aspect ratio.
  const int size = options_.image_size;
  const double aspect = options_.square ? 1.0 : std::clamp(draw.aspect, 0.25, 4.0);
  const int width = aspect >= 1 ? size : std::max(32, static_cast<int>(std::lround(size * aspect)));
  const int height =
      aspect >= 1 ? std::max(32, static_cast<int>(std::lround(size / aspect))) : size;
  const double focal = 0.5 * size / std::tan(0.5 * draw.fov_deg * kDegrees);
  const Intrinsics intrinsics =
      IntrinsicsFromPix3d(focal, 0.5 * width, 0.5 * height, width, height);
  const double elevation = std::clamp(draw.elevation_deg * domain.elevation_scale, -10.0, 89.0);
  const double fill = std::clamp(draw.fill * domain.fill_scale, 0.08, 1.0);
  double distance = 1.0 / std::sin(std::atan(fill * std::tan(0.5 * draw.fov_deg * kDegrees)));
  CameraFrame camera;
  std::array<double, 4> target_box{};
  for (int refine = 0; refine < 3; ++refine) {
    camera = CameraFrame::Spec(draw.azimuth_deg, elevation, distance, draw.inplane_deg);
    target_box = ProjectedBox(target.mesh, camera, intrinsics);
    const double box_width = target_box[2] - target_box[0],
                 box_height = target_box[3] - target_box[1];
    if (!(box_width > 0 && box_height > 0)) break;
    // The table's share of the larger side, and never more than the frame
    // holds (a tall wardrobe in a wide image).
    const double scale = std::max({std::max(box_width, box_height) / (fill * size),
                                   box_width / (0.96 * width), box_height / (0.96 * height)});
    distance = std::max(1.05, distance * scale);
  }
  camera = CameraFrame::Spec(draw.azimuth_deg, elevation, distance, draw.inplane_deg);
  target_box = ProjectedBox(target.mesh, camera, intrinsics);
  if (camera.position.y() < floor_y + 0.05) return std::nullopt;  // under the floor
  // Aim so that the target's box sits a little off centre, inside the
  // frame; with the domain's truncation chance, far enough for the border
  // to cut it. Turning the camera moves the box by about the pixel offset.
  const double aim_angle = Uniform(random, 0, 2 * M_PI);
  const double box_width = target_box[2] - target_box[0];
  const double box_height = target_box[3] - target_box[1];
  double offset_x, offset_y;  // of the box centre from the image centre
  const bool truncating = Chance(random, domain.truncation);
  if (truncating) {
    // Past the border by 10-40 % of the box's extent, toward aim_angle.
    const double cut = Uniform(random, 0.1, 0.4);
    offset_x = std::cos(aim_angle) * (0.5 * (width - box_width) + cut * box_width);
    offset_y = std::sin(aim_angle) * (0.5 * (height - box_height) + cut * box_height);
  } else {
    const double slack_x = std::max(0.0, 0.5 * (width - box_width) - 1);
    const double slack_y = std::max(0.0, 0.5 * (height - box_height) - 1);
    offset_x = std::clamp(0.06 * size * std::cos(aim_angle), -slack_x, slack_x);
    offset_y = std::clamp(0.06 * size * std::sin(aim_angle), -slack_y, slack_y);
  }
  double aim_x = offset_x - (0.5 * (target_box[0] + target_box[2]) - 0.5 * width);
  double aim_y = offset_y - (0.5 * (target_box[1] + target_box[3]) - 0.5 * height);
  const CameraFrame centred = camera;
  camera = AimOffCentre(centred, aim_x, aim_y, focal);
  // Perspective reshapes the box as the camera turns: nudge it back in.
  for (int nudge = 0; nudge < 4 && !truncating; ++nudge) {
    const auto aimed = ProjectedBox(target.mesh, camera, intrinsics);
    const double dx = aimed[0] < 0 ? 1 - aimed[0] : (aimed[2] > width ? width - 1 - aimed[2] : 0);
    const double dy = aimed[1] < 0 ? 1 - aimed[1] : (aimed[3] > height ? height - 1 - aimed[3] : 0);
    if (dx == 0 && dy == 0) break;
    aim_x += dx;
    aim_y += dy;
    camera = AimOffCentre(centred, aim_x, aim_y, focal);
  }
  return Shot{intrinsics, camera, width, height, focal};
}

Engine::Room Engine::BuildRoom(const ModelAsset& target, const CameraFrame& camera, double floor_y,
                               std::mt19937_64* random) const {
  const SynthDomain& domain = options_.domain;
  Room room;
  // Room around target and camera, in target radii (real sizes when known).
  const double to_radii = target.radius_cm > 0 ? 1.0 / target.radius_cm : 1.0 / 60.0;
  const double camera_reach = std::hypot(camera.position.x(), camera.position.z());
  const double half =
      std::max(camera_reach + Uniform(random, 0.5, 1.5),
               std::max(target.footprint_radius + 1.0, Uniform(random, 180, 350) * to_radii));
  const double ceiling =
      std::max(camera.position.y() + 0.5, floor_y + Uniform(random, 240, 300) * to_radii);
  const Eigen::Vector2d room_shift(Uniform(random, -0.3, 0.3) * half,
                                   Uniform(random, -0.3, 0.3) * half);
  const float x0 = static_cast<float>(room_shift.x() - half),
              x1 = static_cast<float>(room_shift.x() + half);
  const float z0 = static_cast<float>(room_shift.y() - half),
              z1 = static_cast<float>(room_shift.y() + half);
  // Keep the camera inside.
  const float cx = static_cast<float>(camera.position.x()),
              cz = static_cast<float>(camera.position.z());
  const float lx0 = std::min(x0, cx - 0.3f), lx1 = std::max(x1, cx + 0.3f);
  const float lz0 = std::min(z0, cz - 0.3f), lz1 = std::max(z1, cz + 0.3f);
  const float fy = static_cast<float>(floor_y), cy = static_cast<float>(ceiling);
  auto surface = [&](bool textured, double lightness_low, double lightness_high) {
    return internal::RoomSurface(textured, lightness_low, lightness_high, room_textures_,
                                 kRoomLabel, random);
  };
  const float floor_tile = static_cast<float>(Uniform(random, 60, 140) * to_radii);
  SceneMesh floor = surface(Chance(random, 0.8), 0.3, 0.7);
  AddQuad({lx0, fy, lz0}, {lx1, fy, lz0}, {lx1, fy, lz1}, {lx0, fy, lz1}, floor_tile, &floor.mesh);
  room.meshes.push_back(std::move(floor));
  const bool textured_walls = Chance(random, domain.textured_walls);
  SceneMesh walls = surface(textured_walls, domain.wall_lightness_low, domain.wall_lightness_high);
  float wall_tile = static_cast<float>(Uniform(random, 80, 200) * to_radii);
  if (!wall_photos_.empty()) {
    // Drawn from what `random` would draw next, without taking it: the rest
    // of the image is the same as without photographs.
    std::mt19937_64 next = *random;
    std::mt19937_64 photo_random(Mix(next(), 0x9407u));
    if (Chance(&photo_random, options_.photo_walls)) {
      SceneMaterial& material = walls.materials.front();
      material.texture = wall_photos_[std::uniform_int_distribution<size_t>(
          0, wall_photos_.size() - 1)(photo_random)];
      material.albedo =
          Eigen::Vector3f::Constant(static_cast<float>(Uniform(&photo_random, 0.7, 1)));
      wall_tile = cy - fy;  // one photograph a wall's height high
    }
  }
  AddQuad({lx0, fy, lz1}, {lx1, fy, lz1}, {lx1, cy, lz1}, {lx0, cy, lz1}, wall_tile, &walls.mesh);
  AddQuad({lx1, fy, lz0}, {lx0, fy, lz0}, {lx0, cy, lz0}, {lx1, cy, lz0}, wall_tile, &walls.mesh);
  AddQuad({lx0, fy, lz0}, {lx0, fy, lz1}, {lx0, cy, lz1}, {lx0, cy, lz0}, wall_tile, &walls.mesh);
  AddQuad({lx1, fy, lz1}, {lx1, fy, lz0}, {lx1, cy, lz0}, {lx1, cy, lz1}, wall_tile, &walls.mesh);
  room.meshes.push_back(std::move(walls));
  SceneMesh top = surface(false, 0.85, 0.97);
  AddQuad({lx0, cy, lz0}, {lx1, cy, lz0}, {lx1, cy, lz1}, {lx0, cy, lz1}, 1.0f, &top.mesh);
  room.meshes.push_back(std::move(top));
  room.half = half;
  room.ceiling = ceiling;
  room.shift = room_shift;
  room.lx0 = lx0;
  room.lx1 = lx1;
  room.lz0 = lz0;
  room.lz1 = lz1;
  return room;
}

Json Engine::PlaceOccluders(size_t target_index, const ModelAsset& target,
                            const CameraFrame& camera, double floor_y, Room* room,
                            std::mt19937_64* random) {
  const SynthDomain& domain = options_.domain;
  // Other furniture on the floor, not overlapping the target or the camera.
  const int occluder_count =
      std::uniform_int_distribution<int>(domain.min_occluders, domain.max_occluders)(*random);
  Json occluder_ids = Json::array();
  std::vector<std::pair<Eigen::Vector2d, double>> footprints = {
      {Eigen::Vector2d::Zero(), target.footprint_radius}};
  for (int k = 0; k < occluder_count; ++k) {
    const size_t other = std::uniform_int_distribution<size_t>(0, models_.size() - 1)(*random);
    if (other == target_index) continue;
    absl::StatusOr<const ModelAsset*> other_asset = assets_->Get(other);
    if (!other_asset.ok()) continue;
    const ModelAsset& asset = **other_asset;
    Placement placement;
    placement.model = other;
    placement.scale = target.radius_cm > 0 && asset.radius_cm > 0
                          ? std::clamp(asset.radius_cm / target.radius_cm, 0.3, 3.0)
                          : Uniform(random, 0.5, 1.5);
    placement.yaw_deg = Uniform(random, 0, 360);
    const double radius = asset.footprint_radius * placement.scale;
    const Eigen::Vector2d camera_xz(camera.position.x(), camera.position.z());
    bool placed = false;
    for (int tries = 0; tries < 10 && !placed; ++tries) {
      Eigen::Vector2d centre;
      if (Chance(random, domain.occluder_in_front)) {
        // Somewhere on the way to the camera, off the line a little.
        const double along = Uniform(random, 0.3, 0.75);
        const Eigen::Vector2d side(-camera_xz.y(), camera_xz.x());
        centre = along * camera_xz +
                 Uniform(random, -0.8, 0.8) * target.footprint_radius * side.normalized();
      } else {
        const double angle = Uniform(random, 0, 2 * M_PI);
        const double reach_out = target.footprint_radius + radius + Uniform(random, 0.1, 1.5);
        centre = reach_out * Eigen::Vector2d(std::cos(angle), std::sin(angle));
      }
      bool clear = (centre - camera_xz).norm() > radius + 0.3;
      for (const auto& [other_centre, other_radius] : footprints) {
        clear = clear && (centre - other_centre).norm() > radius + other_radius;
      }
      clear = clear && centre.x() - radius > room->lx0 && centre.x() + radius < room->lx1 &&
              centre.y() - radius > room->lz0 && centre.y() + radius < room->lz1;
      if (!clear) continue;
      placement.position = Eigen::Vector3d(
          centre.x(), floor_y + 1e-3 - placement.scale * asset.box_min.y(), centre.y());
      footprints.emplace_back(centre, radius);
      placed = true;
    }
    if (!placed) continue;
    SceneMesh mesh;
    mesh.mesh = Transformed(asset, placement);
    mesh.materials = asset.materials;
    mesh.label = static_cast<uint8_t>(kFirstOccluderLabel + occluder_ids.size());
    room->meshes.push_back(std::move(mesh));
    occluder_ids.push_back(models_[other].source.id);
  }
  return occluder_ids;
}

std::vector<PointLight> Engine::PlaceLights(const Room& room, double floor_y,
                                            std::mt19937_64* random) const {
  const SynthDomain& domain = options_.domain;
  // Lights: ambient and 1..max point lights high in the room.
  std::vector<PointLight> lights;
  const int light_count = std::uniform_int_distribution<int>(1, domain.max_lights)(*random);
  for (int k = 0; k < light_count; ++k) {
    PointLight light;
    const double angle = Uniform(random, 0, 2 * M_PI),
                 reach_out = Uniform(random, 0.2, 0.85) * room.half;
    light.position =
        Eigen::Vector3d(room.shift.x() + reach_out * std::cos(angle),
                        floor_y + Uniform(random, 0.6, 0.95) * (room.ceiling - floor_y),
                        room.shift.y() + reach_out * std::sin(angle));
    light.colour = internal::LightColour(light_count, random);
    lights.push_back(light);
  }
  return lights;
}

absl::StatusOr<Json> Engine::Attempt(int64_t index, std::mt19937_64* random, bool* retry) {
  const SynthDomain& domain = options_.domain;
  DMASK_ASSIGN_OR_RETURN(CameraRow draw, prior_->Draw(categories_, options_.uniform_pose, random));
  const size_t target_index = PickModel(draw.category, random);
  absl::StatusOr<const ModelAsset*> target_asset = assets_->Get(target_index);
  if (!target_asset.ok()) {
    std::lock_guard<std::mutex> lock(unusable_mutex_);
    unusable_[target_index] = std::string(target_asset.status().message());
    *retry = true;
    return Json();
  }
  const ModelAsset& target = **target_asset;
  const EligibleModel& target_model = models_[target_index];
  const double floor_y = target.box_min.y() - 1e-3;

  const std::optional<Shot> shot = FrameTarget(draw, target, floor_y, random);
  if (!shot) {
    *retry = true;
    return Json();
  }
  const CameraFrame& camera = shot->camera;
  const Intrinsics& intrinsics = shot->intrinsics;
  const int width = shot->width, height = shot->height;
  const double focal = shot->focal;

  Room room = BuildRoom(target, camera, floor_y, random);

  SceneMesh target_mesh;
  target_mesh.mesh = target.mesh;
  target_mesh.materials = target.materials;
  target_mesh.label = kTargetLabel;
  room.meshes.push_back(std::move(target_mesh));

  const Json occluder_ids = PlaceOccluders(target_index, target, camera, floor_y, &room, random);

  const std::vector<PointLight> lights = PlaceLights(room, floor_y, random);

  ShadingOptions shading;
  shading.supersampling = options_.supersampling;
  shading.ambient = static_cast<float>(Uniform(random, domain.ambient_low, domain.ambient_high)) *
                    Eigen::Vector3f(static_cast<float>(Uniform(random, 0.9, 1.0)), 1.0f,
                                    static_cast<float>(Uniform(random, 0.9, 1.1)));
  DMASK_ASSIGN_OR_RETURN(std::unique_ptr<SceneRenderer> renderer,
                         SceneRenderer::Create(std::move(room.meshes)));
  DMASK_ASSIGN_OR_RETURN(ShadedImages shaded,
                         renderer->Render(camera, intrinsics, lights, shading));
  DMASK_ASSIGN_OR_RETURN(RenderedImages amodal_render,
                         target.caster->Render(camera, intrinsics, /*depth_and_normals=*/false));
  const cv::Mat1b visible = shaded.labels == kTargetLabel;
  const cv::Mat1b& amodal = amodal_render.silhouette;
  const int visible_pixels = cv::countNonZero(visible);
  const int amodal_pixels = cv::countNonZero(amodal);
  // Redrawn: a target hardly visible, mostly hidden, or mostly out of frame.
  const auto framed = ProjectedBox(target.mesh, camera, intrinsics);
  const double framed_area =
      std::max(0.0, std::min<double>(framed[2], width) - std::max(0.0, framed[0])) *
      std::max(0.0, std::min<double>(framed[3], height) - std::max(0.0, framed[1]));
  const double box_area = (framed[2] - framed[0]) * (framed[3] - framed[1]);
  if (visible_pixels < 0.005 * width * height || visible_pixels < 0.25 * amodal_pixels ||
      framed_area < 0.5 * box_area) {
    *retry = true;
    return Json();
  }

  int quality = 0;
  const cv::Mat3b photo = internal::Photograph(shaded.colour, domain, random, &quality);

  // The predicted mask.
  const double level_draw = Uniform(random, 0, 1);
  const std::vector<MaskDegradation>& levels = PredictedMaskLevels();
  const MaskDegradation& level =
      level_draw < domain.predicted_light
          ? levels[0]
          : (level_draw < domain.predicted_light + domain.predicted_medium ? levels[1] : levels[2]);
  std::mt19937 mask_random(static_cast<uint32_t>((*random)()));
  cv::Mat1b predicted = DegradeMask(visible, level, &mask_random);

  const ProxyTargets targets = ProxyTargetsOf(shaded);

  // Labels from the camera as built.
  const Extrinsics extrinsics = ExtrinsicsFromCamera(camera);
  const ViewAngles angles = AnglesFromExtrinsics(extrinsics.rotation, extrinsics.translation);
  const cv::Rect box = cv::boundingRect(visible);
  const auto projected = ProjectedBox(target.mesh, camera, intrinsics);
  const bool truncated =
      projected[0] < 0 || projected[1] < 0 || projected[2] > width || projected[3] > height;
  const double hidden =
      amodal_pixels > 0 ? 1.0 - static_cast<double>(visible_pixels) / amodal_pixels : 0;
  const ImagePaths paths = PathsFor(target_model.source.category, index);
  for (const std::string* path : {&paths.image, &paths.mask, &paths.amodal, &paths.predicted,
                                  &paths.normal, &paths.reshading, &paths.depth}) {
    const std::string full = options_.out + "/" + *path;
    DMASK_RETURN_IF_ERROR(MakeDirectories(full.substr(0, full.rfind('/'))));
  }
  const std::string& out = options_.out;
  DMASK_RETURN_IF_ERROR(
      WriteImage(out + "/" + paths.image, photo, {cv::IMWRITE_JPEG_QUALITY, quality}));
  DMASK_RETURN_IF_ERROR(WriteImage(out + "/" + paths.mask, visible));
  DMASK_RETURN_IF_ERROR(WriteImage(out + "/" + paths.amodal, amodal));
  DMASK_RETURN_IF_ERROR(WriteImage(out + "/" + paths.predicted, predicted));
  DMASK_RETURN_IF_ERROR(WriteImage(out + "/" + paths.normal, targets.normals));
  DMASK_RETURN_IF_ERROR(WriteImage(out + "/" + paths.reshading, targets.reshading));
  DMASK_RETURN_IF_ERROR(WriteImage(out + "/" + paths.depth, targets.depth));
  DMASK_RETURN_IF_ERROR(EnsureModelFile(target_index, target));

  const Eigen::Vector3d centre = camera.position;
  Json record = {
      {"index", index},
      {"img", paths.image},
      {"mask", paths.mask},
      {"model", target_model.dataset_path},
      {"category", target_model.source.category},
      {"img_size", {width, height}},
      {"focal_length", FocalPixelsToMm(focal, width, height)},
      {"K", {focal, intrinsics.cx, intrinsics.cy}},
      {"bbox", {box.x, box.y, box.x + box.width, box.y + box.height}},
      {"rot_mat", MatrixJson(extrinsics.rotation)},
      {"trans_mat",
       {extrinsics.translation.x(), extrinsics.translation.y(), extrinsics.translation.z()}},
      {"cam_position", {centre.x(), centre.y(), centre.z()}},
      {"inplane_rotation", angles.inplane_deg * kDegrees},
      {"truncated", truncated},
      {"occluded", hidden > 0.2},
      {"slightly_occluded", hidden > 0.02 && hidden <= 0.2},
      {"azimuth", angles.azimuth_deg},
      {"elevation", angles.elevation_deg},
      {"inplane", angles.inplane_deg},
      {"amodal_mask", paths.amodal},
      {"predicted_mask", paths.predicted},
      {"predicted_mask_level", level.name},
      {"normal", paths.normal},
      {"reshading", paths.reshading},
      {"depth", paths.depth},
      {"depth_scale", kDepthScale},
      {"visible_fraction", 1.0 - hidden},
      {"occluders", occluder_ids},
      {"source_model", target_model.source.id},
      {"domain", domain.name},
  };
  return record;
}

// ---- Journal and final files ------------------------------------------------------

// Reads the journal's complete records; a torn last line (a kill mid-write)
// is cut off so appends continue cleanly.
absl::StatusOr<std::map<int64_t, Json>> ReadJournal(const std::string& path) {
  std::map<int64_t, Json> records;
  std::ifstream in(path, std::ios::binary);
  if (!in) return records;
  std::string line;
  int64_t good_bytes = 0, offset = 0;
  while (std::getline(in, line)) {
    const bool complete = !in.eof();
    offset += static_cast<int64_t>(line.size()) + 1;
    if (!complete) break;
    Json record = Json::parse(line, nullptr, /*allow_exceptions=*/false);
    if (record.is_discarded() || !record.contains("index") || !record["index"].is_number()) {
      break;
    }
    const int64_t index = record["index"].get<int64_t>();
    records[index] = std::move(record);
    good_bytes = offset;
  }
  in.close();
  if (::truncate(path.c_str(), good_bytes) != 0) {
    return absl::InternalError(absl::StrCat("cannot trim the journal '", path, "'"));
  }
  return records;
}

// Whether every file a record names is there (a journaled image whose files
// were deleted is made again).
bool FilesPresent(const std::string& root, const Json& record) {
  for (const char* field :
       {"img", "mask", "amodal_mask", "predicted_mask", "normal", "reshading", "depth", "model"}) {
    if (!FileExists(root + "/" + record[field].get<std::string>())) return false;
  }
  return true;
}

// The active-vision domain in two halves, so that each can be had alone (a
// transfer set that differs in its look only, or in its scene only); the
// scene in three parts, for the same reason.
// The look: darker and harsher light (one strong lamp), darker and more often
// textured walls, noisier and softer pictures.
void SetActiveVisionLook(SynthDomain* domain) {
  domain->textured_walls = 0.7;
  domain->wall_lightness_low = 0.25;
  domain->wall_lightness_high = 0.7;
  domain->max_lights = 1;
  domain->ambient_low = 0.03;
  domain->ambient_high = 0.1;
  domain->exposure_low = 0.45;
  domain->exposure_high = 0.75;
  domain->blur = 0.6;
  domain->noise_max = 0.05;
  domain->jpeg_quality_low = 55;
  domain->jpeg_quality_high = 85;
}

// The cameras: a robot's, lower and farther away.
void SetActiveVisionCameras(SynthDomain* domain) {
  domain->elevation_scale = 0.5;
  domain->fill_scale = 0.65;
}

// The clutter: more and closer occluders, more targets cut by the border.
void SetActiveVisionClutter(SynthDomain* domain) {
  domain->min_occluders = 1;
  domain->max_occluders = 3;
  domain->occluder_in_front = 0.75;
  domain->truncation = 0.35;
}

// The masks: a detector's, worse.
void SetActiveVisionMasks(SynthDomain* domain) {
  domain->predicted_light = 0.2;
  domain->predicted_medium = 0.4;
}

// A robot's view of cluttered homes: its look and its scene's three parts, in
// the order the presets are listed.
using DomainPart = void (*)(SynthDomain*);
const std::vector<std::pair<std::string, std::vector<DomainPart>>>& DomainPresets() {
  static const auto* const presets =
      new std::vector<std::pair<std::string, std::vector<DomainPart>>>{
          {"pix3d", {}},
          {"active-vision",
           {SetActiveVisionLook, SetActiveVisionCameras, SetActiveVisionClutter,
            SetActiveVisionMasks}},
          {"active-vision-look", {SetActiveVisionLook}},
          {"active-vision-scene",
           {SetActiveVisionCameras, SetActiveVisionClutter, SetActiveVisionMasks}},
          {"active-vision-cameras", {SetActiveVisionCameras}},
          {"active-vision-clutter", {SetActiveVisionClutter}},
          {"active-vision-masks", {SetActiveVisionMasks}},
      };
  return *presets;
}

}  // namespace

absl::StatusOr<SynthDomain> SynthDomain::Preset(const std::string& name) {
  for (const auto& [preset, parts] : DomainPresets()) {
    if (preset != name) continue;
    SynthDomain domain;
    domain.name = name;
    for (const DomainPart set : parts) set(&domain);
    return domain;
  }
  return absl::InvalidArgumentError(absl::StrCat("domain: unknown '", name, "'; the presets are ",
                                                 absl::StrJoin(PresetNames(), ", ")));
}

const std::vector<std::string>& SynthDomain::PresetNames() {
  static const auto* const names = [] {
    auto* names = new std::vector<std::string>;
    for (const auto& preset : DomainPresets()) names->push_back(preset.first);
    return names;
  }();
  return *names;
}

absl::Status SynthDomain::Check() const {
  auto probability = [](double p) { return p >= 0 && p <= 1; };
  if (min_occluders < 0 || max_occluders > 8 || min_occluders > max_occluders) {
    return absl::InvalidArgumentError("domain: occluders must satisfy 0 <= min <= max <= 8");
  }
  if (!probability(occluder_in_front) || !probability(truncation) || !probability(textured_walls) ||
      !probability(blur) || !probability(predicted_light) || !probability(predicted_medium) ||
      predicted_light + predicted_medium > 1) {
    return absl::InvalidArgumentError("domain: chances must lie in [0, 1]");
  }
  if (max_lights < 1 || max_lights > 8) {
    return absl::InvalidArgumentError("domain: max_lights must be in 1..8");
  }
  if (!(ambient_low >= 0 && ambient_low <= ambient_high) ||
      !(exposure_low > 0 && exposure_low <= exposure_high) ||
      !(wall_lightness_low >= 0 && wall_lightness_low <= wall_lightness_high &&
        wall_lightness_high <= 1)) {
    return absl::InvalidArgumentError("domain: a range has low above high or is out of bounds");
  }
  if (!(elevation_scale >= 0) || !(fill_scale > 0) || !(noise_max >= 0 && noise_max < 1)) {
    return absl::InvalidArgumentError("domain: elevation_scale, fill_scale or noise_max is bad");
  }
  if (jpeg_quality_low < 1 || jpeg_quality_high > 100 || jpeg_quality_low > jpeg_quality_high) {
    return absl::InvalidArgumentError(
        "domain: JPEG qualities must satisfy 1 <= low <= high <= 100");
  }
  return absl::OkStatus();
}

Json SynthDomain::ToJson() const {
  return {{"name", name},
          {"occluders", {min_occluders, max_occluders}},
          {"occluder_in_front", occluder_in_front},
          {"truncation", truncation},
          {"textured_walls", textured_walls},
          {"wall_lightness", {wall_lightness_low, wall_lightness_high}},
          {"max_lights", max_lights},
          {"ambient", {ambient_low, ambient_high}},
          {"exposure", {exposure_low, exposure_high}},
          {"elevation_scale", elevation_scale},
          {"fill_scale", fill_scale},
          {"blur", blur},
          {"noise_max", noise_max},
          {"jpeg_quality", {jpeg_quality_low, jpeg_quality_high}},
          {"predicted_mask_levels",
           {predicted_light, predicted_medium, 1 - predicted_light - predicted_medium}}};
}

absl::Status SynthOptions::Check() const {
  if (libraries.empty()) return absl::InvalidArgumentError("synth needs at least one --library");
  if (out.empty()) return absl::InvalidArgumentError("synth needs --out DIR");
  if (images < 1 || images > 100'000'000) {
    return absl::InvalidArgumentError(absl::StrCat("images must be in 1..1e8, got ", images));
  }
  if (image_size < 32 || image_size > 4096) {
    return absl::InvalidArgumentError(
        absl::StrCat("image size must be in 32..4096, got ", image_size));
  }
  if (supersampling < 1 || supersampling > 8) {
    return absl::InvalidArgumentError("supersampling must be in 1..8");
  }
  if (!(test_images >= 0 && test_images <= 1) || !(test_models >= 0 && test_models <= 1)) {
    return absl::InvalidArgumentError("test shares must lie in [0, 1]");
  }
  for (const std::string& category : categories) {
    if (!IsPix3dCategory(category)) {
      return absl::InvalidArgumentError(
          absl::StrCat("category: '", category, "' is not one of Pix3D's"));
    }
  }
  if (!(photo_walls >= 0 && photo_walls <= 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("photo_walls must lie in [0, 1], got ", photo_walls));
  }
  return domain.Check();
}

Json SynthOptions::ToJson() const {
  return {{"libraries", libraries},
          {"images", images},
          {"seed", seed},
          {"image_size", image_size},
          {"square", square},
          {"domain", domain.ToJson()},
          {"categories", categories},
          {"camera_prior", camera_prior.empty() ? "built-in" : camera_prior},
          {"uniform_pose", uniform_pose},
          {"supersampling", supersampling},
          {"test_images", test_images},
          {"test_models", test_models},
          {"format", 1}};
}

absl::StatusOr<SynthSummary> RunSynth(const SynthOptions& options) {
  DMASK_RETURN_IF_ERROR(options.Check());
  const auto start = std::chrono::steady_clock::now();
  CameraPrior custom_prior;
  const CameraPrior* prior = &CameraPrior::BuiltIn();
  if (!options.camera_prior.empty()) {
    DMASK_ASSIGN_OR_RETURN(custom_prior, CameraPrior::Read(options.camera_prior));
    prior = &custom_prior;
  }
  SynthSummary summary;
  Engine engine(options, prior);
  DMASK_RETURN_IF_ERROR(engine.Prepare(&summary));

  // The options a folder was made with must match; a different seed or
  // library in the same folder would mix two datasets.
  DMASK_RETURN_IF_ERROR(MakeDirectories(options.out));
  const std::string config_path = options.out + "/synth.json";
  Json config = options.ToJson();
  if (!options.wall_photos.empty()) {
    config["wall_photos"] = engine.wall_photo_record();
    config["photo_walls"] = options.photo_walls;
  }
  if (FileExists(config_path)) {
    DMASK_ASSIGN_OR_RETURN(const std::string text, ReadFile(config_path));
    const Json existing = Json::parse(text, nullptr, /*allow_exceptions=*/false);
    if (existing.is_discarded()) {
      return absl::DataLossError(absl::StrCat(config_path, " is not valid JSON"));
    }
    for (const auto& [key, value] : config.items()) {
      if (key == "images") continue;  // more images extend a dataset
      if (!existing.contains(key) || existing[key] != value) {
        return absl::FailedPreconditionError(
            absl::StrCat(options.out, " holds a dataset made with other options ('", key, "' was ",
                         existing.contains(key) ? existing[key].dump() : "absent", ", now ",
                         value.dump(), "); use another --out or the same options"));
      }
    }
  }
  DMASK_RETURN_IF_ERROR(WriteFileAtomically(config_path, config.dump(2) + "\n"));

  const std::string journal_path = options.out + "/journal.jsonl";
  using Records = std::map<int64_t, Json>;
  DMASK_ASSIGN_OR_RETURN(Records records, ReadJournal(journal_path));
  std::vector<int64_t> missing;
  for (int64_t i = 0; i < options.images; ++i) {
    auto it = records.find(i);
    if (it == records.end() || !FilesPresent(options.out, it->second)) missing.push_back(i);
  }
  const int journal = ::open(journal_path.c_str(), O_WRONLY | O_APPEND | O_CREAT | O_CLOEXEC, 0644);
  if (journal < 0) {
    return absl::InternalError(absl::StrCat("cannot open the journal '", journal_path, "'"));
  }
  std::mutex mutex;  // of the journal, records and summary
  const absl::Status status = ParallelForStatus(
      static_cast<int64_t>(missing.size()), options.jobs, options.progress ? "synth" : "",
      [&](int64_t k, int) -> absl::Status {
        const int64_t index = missing[static_cast<size_t>(k)];
        DMASK_ASSIGN_OR_RETURN(Json record, engine.Make(index));
        const std::string line = record.dump() + "\n";
        std::lock_guard<std::mutex> lock(mutex);
        if (::write(journal, line.data(), line.size()) != static_cast<ssize_t>(line.size()) ||
            ::fdatasync(journal) != 0) {
          return absl::InternalError(absl::StrCat("cannot append to '", journal_path, "'"));
        }
        records[index] = std::move(record);
        ++summary.rendered;
        return absl::OkStatus();
      });
  ::close(journal);
  DMASK_RETURN_IF_ERROR(status);

  // The dataset's annotation files, from every record up to `images`.
  std::vector<const Json*> all;
  for (int64_t i = 0; i < options.images; ++i) {
    const Json& record = records.at(i);
    all.push_back(&record);
    ++summary.per_category[record["category"].get<std::string>()];
  }
  DMASK_RETURN_IF_ERROR(WritePix3dAnnotations(
      options.out, all,
      [&](const Json& record) {
        return static_cast<double>(Mix(options.seed ^ 0x5151u, record["index"].get<uint64_t>()) >>
                                   11) /
                   static_cast<double>(uint64_t{1} << 53) <
               options.test_images;
      },
      [&](const Json& record) { return engine.IsTestModel(record["model"].get<std::string>()); }));
  summary.images = options.images;
  summary.unusable_models = engine.UnusableModels();
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace dmask
