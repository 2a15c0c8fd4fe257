#include "synth/walk.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <set>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "codec/image_io.h"
#include "renderer/mesh_io.h"
#include "renderer/scene_renderer.h"
#include "scene/boxes.h"
#include "scene/posed_images.h"
#include "synth/scene_parts.h"
#include "util/file.h"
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
constexpr uint8_t kRoomLabel = 0;  // objects are 1 + their index

// Bounding-sphere radii (cm) of models whose library gives no real size.
double TypicalRadiusCm(const std::string& category) {
  static const std::map<std::string, double> radii = {
      {"bed", 120},  {"bookcase", 100}, {"chair", 55}, {"desk", 80},     {"misc", 50},
      {"sofa", 110}, {"table", 80},     {"tool", 30},  {"wardrobe", 110}};
  const auto found = radii.find(category);
  return found == radii.end() ? 60 : found->second;
}

Json Matrix(const Eigen::Matrix3d& m) {
  return {{m(0, 0), m(0, 1), m(0, 2)}, {m(1, 0), m(1, 1), m(1, 2)}, {m(2, 0), m(2, 1), m(2, 2)}};
}

struct Object {
  size_t model = 0;
  const ModelAsset* asset = nullptr;
  double scale = 1;  // metres per normalized unit
  double yaw_deg = 0;
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();  // of the box, world
  double footprint = 0;                              // radius on the floor, metres
  Eigen::Matrix3d ObjectToWorld() const {
    return Eigen::AngleAxisd(yaw_deg * kDegrees, Eigen::Vector3d::UnitZ()).toRotationMatrix() *
           BoxFromObject();
  }
  LabelledBox Box(const std::string& category, const std::string& model_path) const {
    LabelledBox box;
    box.category = category;
    box.model = model_path;
    box.centroid = centre;
    box.dimensions = scale * BoxFromObject().cwiseAbs() * (asset->box_max - asset->box_min);
    box.rotations_deg = Eigen::Vector3d(0, 0, yaw_deg);
    return box;
  }
};

SceneMesh ObjectMesh(const Object& object, size_t index) {
  SceneMesh mesh;
  mesh.mesh = object.asset->mesh;
  const Eigen::Matrix3f rotation = object.ObjectToWorld().cast<float>();
  const Eigen::Vector3f box_centre =
      (0.5 * (object.asset->box_min + object.asset->box_max)).cast<float>();
  for (Eigen::Vector3f& vertex : mesh.mesh.vertices) {
    vertex = static_cast<float>(object.scale) * (rotation * (vertex - box_centre)) +
             object.centre.cast<float>();
  }
  mesh.materials = object.asset->materials;
  mesh.label = static_cast<uint8_t>(index + 1);
  return mesh;
}

class Walker {
 public:
  explicit Walker(const WalkOptions& options) : options_(options) {}
  absl::Status Prepare(WalkSummary* summary);
  // Makes scene `index` whole; returns its image and object-view counts.
  absl::Status MakeScene(int index, int64_t* images, int64_t* views);
  std::vector<std::string> Unusable() const {
    std::vector<std::string> out;
    for (const auto& [model, reason] : unusable_) out.push_back(reason);
    return out;
  }

 private:
  // What every image of a scene shares.
  struct View {
    const SceneRenderer* renderer;
    const std::vector<PointLight>* lights;
    const ShadingOptions* shading;
    const std::vector<Object>* objects;
    Intrinsics intrinsics;
    std::string root;  // the scene's folder
    uint64_t seed;     // of the images' camera effects
  };
  struct Room {  // metres: the floor spans ±half_x, ±half_y at z = 0
    double half_x = 0, half_y = 0, ceiling = 0;
  };
  std::vector<Object> Furnish(const Room& room, std::mt19937_64* random);
  // Floor, four walls and ceiling, in the domain's look.
  std::vector<SceneMesh> RoomMeshes(const Room& room, std::mt19937_64* random) const;
  std::vector<PointLight> Lights(const Room& room, std::mt19937_64* random) const;
  // Grid positions clear of the furniture, `orientations` headings at each.
  void WalkCameras(const Room& room, const std::vector<Object>& objects,
                   std::vector<CameraFrame>* cameras, std::vector<std::string>* names) const;
  // Renders and writes one image; returns its truth ("views" entry).
  absl::StatusOr<Json> MakeView(const View& view, const CameraFrame& camera,
                                const std::string& name, int64_t index) const;

  const WalkOptions& options_;
  std::vector<std::unique_ptr<Library>> libraries_;
  std::vector<EligibleModel> models_;
  std::vector<size_t> wanted_;  // indices of models of the wanted categories
  std::unique_ptr<AssetCache> assets_;
  std::vector<std::shared_ptr<const cv::Mat3f>> room_textures_;
  std::map<size_t, std::string> unusable_;
  std::set<size_t> written_models_;
};

absl::Status Walker::Prepare(WalkSummary* summary) {
  DMASK_RETURN_IF_ERROR(
      internal::OpenEligibleModels(options_.libraries, options_.library, &libraries_, &models_));
  for (size_t i = 0; i < models_.size(); ++i) {
    const std::string& category = models_[i].source.category;
    if (options_.categories.empty() ||
        std::count(options_.categories.begin(), options_.categories.end(), category) > 0) {
      wanted_.push_back(i);
    }
  }
  if (wanted_.empty()) {
    return absl::InvalidArgumentError("the libraries hold no model of the categories asked for");
  }
  summary->models = static_cast<int64_t>(models_.size());
  assets_ = std::make_unique<AssetCache>(&models_);
  room_textures_ = internal::RoomTextures(models_.size(), assets_.get());
  return absl::OkStatus();
}

std::vector<Object> Walker::Furnish(const Room& room, std::mt19937_64* random) {
  const double half_x = room.half_x, half_y = room.half_y;
  std::vector<Object> objects;
  const int count =
      std::uniform_int_distribution<int>(options_.min_objects, options_.max_objects)(*random);
  for (int k = 0; k < count; ++k) {
    const size_t model =
        wanted_[std::uniform_int_distribution<size_t>(0, wanted_.size() - 1)(*random)];
    absl::StatusOr<const ModelAsset*> asset = assets_->Get(model);
    if (!asset.ok()) {
      unusable_[model] = std::string(asset.status().message());
      continue;
    }
    Object object;
    object.model = model;
    object.asset = *asset;
    const double radius_cm = object.asset->radius_cm > 0
                                 ? object.asset->radius_cm
                                 : TypicalRadiusCm(models_[model].source.category);
    object.scale = radius_cm / 100.0;
    object.footprint = object.scale * object.asset->footprint_radius;
    bool placed = false;
    for (int tries = 0; tries < 30 && !placed; ++tries) {
      Eigen::Vector2d at;
      if (Chance(random, 0.5)) {
        // Against a wall, facing into the room.
        const int wall = std::uniform_int_distribution<int>(0, 3)(*random);
        const double along = Uniform(random, -1, 1);
        const double off = 0.05 + object.footprint;
        const Eigen::Vector2d points[4] = {{half_x - off, along * (half_y - off)},
                                           {-half_x + off, along * (half_y - off)},
                                           {along * (half_x - off), half_y - off},
                                           {along * (half_x - off), -half_y + off}};
        const double facing[4] = {180, 0, 270, 90};  // the box's +x, the object's front
        at = points[wall];
        object.yaw_deg = facing[wall] + Uniform(random, -10, 10);
      } else {
        at = Eigen::Vector2d(Uniform(random, -1, 1) * (half_x - object.footprint - 0.05),
                             Uniform(random, -1, 1) * (half_y - object.footprint - 0.05));
        object.yaw_deg = Uniform(random, 0, 360);
      }
      bool clear = std::abs(at.x()) + object.footprint < half_x &&
                   std::abs(at.y()) + object.footprint < half_y;
      for (const Object& other : objects) {
        clear = clear && (at - other.centre.head<2>()).norm() > object.footprint + other.footprint;
      }
      if (!clear) continue;
      const Eigen::Vector3d box_centre = 0.5 * (object.asset->box_min + object.asset->box_max);
      // The lowest point on the floor: the object's y is the world's z.
      object.centre = Eigen::Vector3d(
          at.x(), at.y(), object.scale * (box_centre.y() - object.asset->box_min.y()) + 1e-3);
      object.centre.head<2>() += (object.ObjectToWorld() * (object.scale * box_centre)).head<2>();
      objects.push_back(object);
      placed = true;
    }
  }
  return objects;
}

std::vector<SceneMesh> Walker::RoomMeshes(const Room& room, std::mt19937_64* random) const {
  const SynthDomain& domain = options_.domain;
  std::vector<SceneMesh> meshes;
  auto surface = [&](bool textured, double low, double high) {
    return internal::RoomSurface(textured, low, high, room_textures_, kRoomLabel, random);
  };

  const float x0 = static_cast<float>(-room.half_x), x1 = static_cast<float>(room.half_x);
  const float y0 = static_cast<float>(-room.half_y), y1 = static_cast<float>(room.half_y);
  const float top = static_cast<float>(room.ceiling);
  SceneMesh floor = surface(Chance(random, 0.8), 0.3, 0.7);
  AddQuad({x0, y0, 0}, {x1, y0, 0}, {x1, y1, 0}, {x0, y1, 0},
          static_cast<float>(Uniform(random, 0.6, 1.4)), &floor.mesh);
  meshes.push_back(std::move(floor));
  SceneMesh walls = surface(Chance(random, domain.textured_walls), domain.wall_lightness_low,
                            domain.wall_lightness_high);
  const float tile = static_cast<float>(Uniform(random, 0.8, 2.0));
  AddQuad({x0, y1, 0}, {x1, y1, 0}, {x1, y1, top}, {x0, y1, top}, tile, &walls.mesh);
  AddQuad({x1, y0, 0}, {x0, y0, 0}, {x0, y0, top}, {x1, y0, top}, tile, &walls.mesh);
  AddQuad({x0, y0, 0}, {x0, y1, 0}, {x0, y1, top}, {x0, y0, top}, tile, &walls.mesh);
  AddQuad({x1, y1, 0}, {x1, y0, 0}, {x1, y0, top}, {x1, y1, top}, tile, &walls.mesh);
  meshes.push_back(std::move(walls));
  SceneMesh roof = surface(false, 0.85, 0.97);
  AddQuad({x0, y0, top}, {x1, y0, top}, {x1, y1, top}, {x0, y1, top}, 1.0f, &roof.mesh);
  meshes.push_back(std::move(roof));
  return meshes;
}

std::vector<PointLight> Walker::Lights(const Room& room, std::mt19937_64* random) const {
  const SynthDomain& domain = options_.domain;
  std::vector<PointLight> lights;
  const int light_count = std::uniform_int_distribution<int>(1, domain.max_lights)(*random);
  for (int k = 0; k < light_count; ++k) {
    PointLight light;
    light.position = Eigen::Vector3d(Uniform(random, -0.8, 0.8) * room.half_x,
                                     Uniform(random, -0.8, 0.8) * room.half_y,
                                     Uniform(random, 0.8, 0.95) * room.ceiling);
    light.colour = internal::LightColour(light_count, random);
    lights.push_back(light);
  }
  return lights;
}

void Walker::WalkCameras(const Room& room, const std::vector<Object>& objects,
                         std::vector<CameraFrame>* cameras, std::vector<std::string>* names) const {
  // The walk: grid positions clear of the furniture, `orientations` headings each.
  int position = 0;
  const double margin = 0.4;
  for (double x = -room.half_x + margin; x <= room.half_x - margin + 1e-9;
       x += options_.grid_step_m) {
    for (double y = -room.half_y + margin; y <= room.half_y - margin + 1e-9;
         y += options_.grid_step_m) {
      bool clear = true;
      for (const Object& object : objects) {
        clear = clear &&
                (Eigen::Vector2d(x, y) - object.centre.head<2>()).norm() > object.footprint + 0.25;
      }
      if (!clear) continue;
      for (int k = 0; k < options_.orientations; ++k) {
        const double heading = k * 2 * M_PI / options_.orientations;
        const double pitch = options_.camera_pitch_deg * kDegrees;
        CameraFrame camera;
        camera.position = Eigen::Vector3d(x, y, options_.camera_height_m);
        camera.forward = Eigen::Vector3d(std::cos(heading) * std::cos(pitch),
                                         std::sin(heading) * std::cos(pitch), std::sin(pitch));
        camera.right = camera.forward.cross(Eigen::Vector3d::UnitZ()).normalized();
        camera.up = camera.right.cross(camera.forward).normalized();
        cameras->push_back(camera);
        names->push_back(absl::StrFormat("p%03d_r%02d", position, k));
      }
      ++position;
    }
  }
}

absl::StatusOr<Json> Walker::MakeView(const View& view, const CameraFrame& camera,
                                      const std::string& name, int64_t index) const {
  const SynthDomain& domain = options_.domain;
  DMASK_ASSIGN_OR_RETURN(
      const ShadedImages shaded,
      view.renderer->Render(camera, view.intrinsics, *view.lights, *view.shading));
  std::mt19937_64 image_random(Mix(view.seed, static_cast<uint64_t>(index) + 1));
  int quality = 0;
  const cv::Mat3b photo = internal::Photograph(shaded.colour, domain, &image_random, &quality);
  cv::Mat1w depth(shaded.depth.size());
  cv::Mat1b instances(shaded.labels.size());
  for (int r = 0; r < depth.rows; ++r) {
    for (int c = 0; c < depth.cols; ++c) {
      depth(r, c) = cv::saturate_cast<uint16_t>(shaded.depth(r, c) * 1000.0 + 0.5);
      const uint8_t label = shaded.labels(r, c);
      instances(r, c) = label == ShadedImages::kNoHit ? 0 : label;
    }
  }
  DMASK_RETURN_IF_ERROR(WriteImage(view.root + "/images/" + name + ".jpg", photo,
                                   {cv::IMWRITE_JPEG_QUALITY, quality}));
  DMASK_RETURN_IF_ERROR(WriteImage(view.root + "/depth/" + name + ".png", depth));
  DMASK_RETURN_IF_ERROR(WriteImage(view.root + "/instances/" + name + ".png", instances));
  // The truth: the camera in each object's frame, by the renderer's conventions.
  Json image_views = Json::array();
  for (size_t k = 0; k < view.objects->size(); ++k) {
    const int pixels = cv::countNonZero(instances == static_cast<uint8_t>(k + 1));
    if (pixels == 0) continue;
    const Object& object = (*view.objects)[k];
    const Eigen::Matrix3d to_object = object.ObjectToWorld().transpose();
    CameraFrame in_object;
    in_object.position = to_object * (camera.position - object.centre) / object.scale;
    in_object.forward = to_object * camera.forward;
    in_object.up = to_object * camera.up;
    in_object.right = to_object * camera.right;
    const Extrinsics extrinsics = ExtrinsicsFromCamera(in_object);
    const ViewAngles angles = AnglesFromExtrinsics(extrinsics.rotation, extrinsics.translation);
    const cv::Rect box = cv::boundingRect(instances == static_cast<uint8_t>(k + 1));
    image_views.push_back(
        {{"object", k},
         {"pixels", pixels},
         {"bbox", {box.x, box.y, box.x + box.width, box.y + box.height}},
         {"touches_border", box.x == 0 || box.y == 0 ||
                                box.x + box.width == view.intrinsics.width ||
                                box.y + box.height == view.intrinsics.height},
         {"azimuth", angles.azimuth_deg},
         {"elevation", angles.elevation_deg},
         {"inplane", angles.inplane_deg},
         {"rot_mat", Matrix(extrinsics.rotation)},
         {"trans_mat",
          {extrinsics.translation.x(), extrinsics.translation.y(), extrinsics.translation.z()}}});
  }
  return Json{{"image", name}, {"objects", image_views}};
}

absl::Status Walker::MakeScene(int index, int64_t* image_count, int64_t* view_count) {
  const SynthDomain& domain = options_.domain;
  std::mt19937_64 random(Mix(options_.seed, static_cast<uint64_t>(index) + 1));
  Room room;
  room.half_x = Uniform(&random, 2.0, 3.5);
  room.half_y = Uniform(&random, 2.0, 3.5);
  room.ceiling = Uniform(&random, 2.4, 2.9);
  const std::vector<Object> objects = Furnish(room, &random);
  if (objects.empty()) {
    return absl::InternalError(absl::StrCat("scene ", index, ": no model could be placed"));
  }
  std::vector<SceneMesh> meshes = RoomMeshes(room, &random);
  for (size_t k = 0; k < objects.size(); ++k) meshes.push_back(ObjectMesh(objects[k], k));
  const std::vector<PointLight> lights = Lights(room, &random);
  ShadingOptions shading;
  shading.supersampling = options_.supersampling;
  shading.ambient = static_cast<float>(Uniform(&random, domain.ambient_low, domain.ambient_high)) *
                    Eigen::Vector3f::Ones();
  DMASK_ASSIGN_OR_RETURN(std::unique_ptr<SceneRenderer> renderer,
                         SceneRenderer::Create(std::move(meshes)));

  std::vector<CameraFrame> cameras;
  std::vector<std::string> names;
  WalkCameras(room, objects, &cameras, &names);
  if (cameras.empty()) {
    return absl::InternalError(absl::StrCat("scene ", index, ": no camera position is clear"));
  }

  const std::string root = absl::StrFormat("%s/scenes/%03d", options_.out, index);
  for (const char* folder : {"images", "depth", "instances", "sparse", "labels"}) {
    DMASK_RETURN_IF_ERROR(MakeDirectories(root + "/" + folder));
  }
  for (const Object& object : objects) {
    if (!written_models_.insert(object.model).second) continue;
    const std::string path = options_.out + "/" + models_[object.model].dataset_path;
    DMASK_RETURN_IF_ERROR(MakeDirectories(path.substr(0, path.rfind('/'))));
    DMASK_RETURN_IF_ERROR(WriteObjFile(object.asset->mesh, path));
  }
  const Intrinsics intrinsics =
      Intrinsics::FromVerticalFov(options_.vertical_fov_deg, options_.width, options_.height);
  const uint64_t scene_seed = Mix(options_.seed, 0x5CE0u + static_cast<uint64_t>(index));
  std::vector<Json> views(cameras.size());
  const View view{renderer.get(), &lights, &shading, &objects, intrinsics, root, scene_seed};
  DMASK_RETURN_IF_ERROR(ParallelForStatus(
      static_cast<int64_t>(cameras.size()), options_.jobs,
      options_.progress ? absl::StrFormat("walk %03d", index) : "",
      [&](int64_t i, int) -> absl::Status {
        DMASK_ASSIGN_OR_RETURN(
            views[static_cast<size_t>(i)],
            MakeView(view, cameras[static_cast<size_t>(i)], names[static_cast<size_t>(i)], i));
        return absl::OkStatus();
      }));

  PosedImageSet set;
  for (size_t i = 0; i < cameras.size(); ++i) {
    PosedImage image = PosedImage::FromFrame(cameras[i]);
    image.name = names[i] + ".jpg";
    image.image_path = root + "/images/" + names[i] + ".jpg";
    image.depth_path = root + "/depth/" + names[i] + ".png";
    image.intrinsics = intrinsics;
    set.images.push_back(std::move(image));
  }
  DMASK_RETURN_IF_ERROR(WriteColmapText(set, root + "/sparse"));
  std::vector<LabelledBox> boxes;
  Json object_list = Json::array();
  for (size_t k = 0; k < objects.size(); ++k) {
    const Object& object = objects[k];
    const EligibleModel& model = models_[object.model];
    boxes.push_back(object.Box(model.source.category, "../../../" + model.dataset_path));
    object_list.push_back({{"index", k},
                           {"category", model.source.category},
                           {"model", model.dataset_path},
                           {"source_model", model.source.id},
                           {"scale_m", object.scale},
                           {"yaw_deg", object.yaw_deg},
                           {"centre", {object.centre.x(), object.centre.y(), object.centre.z()}}});
  }
  for (const Json& view : views) *view_count += static_cast<int64_t>(view["objects"].size());
  DMASK_RETURN_IF_ERROR(
      WriteFileAtomically(root + "/labels/scene.json", LabelCloudJson(boxes, "../scene.ply")));
  Json scene = PosedImagesJson(set, root);
  scene["format"] = "dmask walk scene";
  scene["scene"] = index;
  scene["world"] = "z up, metres, the floor at z = 0; cameras as COLMAP's, world to camera";
  scene["room"] = {{"half_x", room.half_x}, {"half_y", room.half_y}, {"ceiling", room.ceiling}};
  scene["objects"] = object_list;
  scene["views"] = views;
  DMASK_RETURN_IF_ERROR(WriteFileAtomically(root + "/scene.json", scene.dump() + "\n"));
  *image_count = static_cast<int64_t>(cameras.size());
  return absl::OkStatus();
}

}  // namespace

absl::Status WalkOptions::Check() const {
  if (libraries.empty()) return absl::InvalidArgumentError("the walk needs at least one --library");
  if (out.empty()) return absl::InvalidArgumentError("the walk needs --out DIR");
  if (scenes < 1 || scenes > kMaxScenes) {
    return absl::InvalidArgumentError(absl::StrCat("scenes must be in 1..", kMaxScenes));
  }
  if (width < kMinSide || height < kMinSide || width > kMaxSide || height > kMaxSide) {
    return absl::InvalidArgumentError(
        absl::StrCat("image sides must be in ", kMinSide, "..", kMaxSide));
  }
  if (!(vertical_fov_deg >= kMinFovDeg && vertical_fov_deg <= kMaxFovDeg)) {
    return absl::InvalidArgumentError(absl::StrCat("the vertical field of view must be in ",
                                                   kMinFovDeg, "..", kMaxFovDeg, " degrees"));
  }
  if (min_objects < 1 || max_objects > kMaxObjects || min_objects > max_objects) {
    return absl::InvalidArgumentError(
        absl::StrCat("objects must satisfy 1 <= min <= max <= ", kMaxObjects));
  }
  if (!(grid_step_m >= kMinGridStepM && grid_step_m <= kMaxGridStepM)) {
    return absl::InvalidArgumentError(
        absl::StrCat("the grid step must be in ", kMinGridStepM, "..", kMaxGridStepM, " m"));
  }
  if (orientations < 1 || orientations > kMaxOrientations) {
    return absl::InvalidArgumentError(
        absl::StrCat("orientations must be in 1..", kMaxOrientations));
  }
  if (!(camera_height_m >= kMinCameraHeightM && camera_height_m <= kMaxCameraHeightM)) {
    return absl::InvalidArgumentError(absl::StrCat("the camera height must be in ",
                                                   kMinCameraHeightM, "..", kMaxCameraHeightM,
                                                   " m (under any ceiling)"));
  }
  if (!(std::abs(camera_pitch_deg) <= kMaxPitchDeg)) {
    return absl::InvalidArgumentError(absl::StrCat("the camera pitch must be in -", kMaxPitchDeg,
                                                   "..", kMaxPitchDeg, " degrees"));
  }
  if (supersampling < 1 || supersampling > kMaxSupersampling) {
    return absl::InvalidArgumentError(
        absl::StrCat("supersampling must be in 1..", kMaxSupersampling));
  }
  return domain.Check();
}

Json WalkOptions::ToJson() const {
  return {{"libraries", libraries},
          {"seed", seed},
          {"domain", domain.ToJson()},
          {"categories", categories},
          {"size", {width, height}},
          {"vertical_fov_deg", vertical_fov_deg},
          {"objects", {min_objects, max_objects}},
          {"grid_step_m", grid_step_m},
          {"orientations", orientations},
          {"camera_height_m", camera_height_m},
          {"camera_pitch_deg", camera_pitch_deg},
          {"supersampling", supersampling},
          {"format", 1}};
}

absl::StatusOr<WalkSummary> RunWalk(const WalkOptions& options) {
  DMASK_RETURN_IF_ERROR(options.Check());
  const auto start = std::chrono::steady_clock::now();
  WalkSummary summary;
  Walker walker(options);
  DMASK_RETURN_IF_ERROR(walker.Prepare(&summary));
  DMASK_RETURN_IF_ERROR(MakeDirectories(options.out));
  const std::string config_path = options.out + "/walk.json";
  const Json config = options.ToJson();
  if (FileExists(config_path)) {
    DMASK_ASSIGN_OR_RETURN(const std::string text, ReadFile(config_path));
    const Json existing = Json::parse(text, nullptr, /*allow_exceptions=*/false);
    if (existing != config) {
      return absl::FailedPreconditionError(
          absl::StrCat(options.out,
                       " holds scenes made with other options (walk.json); use another --out or "
                       "the same options"));
    }
  }
  DMASK_RETURN_IF_ERROR(WriteFileAtomically(config_path, config.dump(2) + "\n"));
  for (int s = 0; s < options.scenes; ++s) {
    const std::string scene_json = absl::StrFormat("%s/scenes/%03d/scene.json", options.out, s);
    int64_t images = 0, views = 0;
    if (FileExists(scene_json)) {
      DMASK_ASSIGN_OR_RETURN(const std::string text, ReadFile(scene_json));
      const Json scene = Json::parse(text, nullptr, /*allow_exceptions=*/false);
      if (!scene.is_discarded() && scene.contains("images") && scene.contains("views")) {
        images = static_cast<int64_t>(scene["images"].size());
        for (const Json& view : scene["views"])
          views += static_cast<int64_t>(view["objects"].size());
      }
    }
    if (images == 0) {
      DMASK_RETURN_IF_ERROR(walker.MakeScene(s, &images, &views));
      ++summary.rendered_scenes;
    }
    summary.images += images;
    summary.object_views += views;
    ++summary.scenes;
  }
  summary.unusable_models = walker.Unusable();
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace dmask
