#include "scene/label.h"

#include <unistd.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "codec/image_io.h"
#include "dataset/pix3d.h"
#include "renderer/category_map.h"
#include "renderer/mesh.h"
#include "renderer/raycaster.h"
#include "util/file.h"
#include "util/hash.h"
#include "util/parallel.h"
#include "util/status.h"
#include "util/strings.h"

namespace dmask {
namespace {

using Json = nlohmann::json;
constexpr double kDegrees = M_PI / 180.0;

// Pix3D's camera (x left, y up, z forward) from COLMAP's (x right, y down).
const Eigen::Matrix3d& Pix3dFromColmap() {
  static const Eigen::Matrix3d flip = Eigen::Vector3d(-1, -1, 1).asDiagonal();
  return flip;
}

// A model normalized by the spec, ready to render.
struct Model {
  TriangleMesh mesh;
  Eigen::Vector3d extent;  // of the normalized mesh's box, object axes
  std::unique_ptr<RayCaster> caster;
};

// One box, placed: its object frame in the world and its model.
struct PlacedObject {
  const Model* model = nullptr;
  std::string dataset_path;  // model/{category}/{folder}/model.obj
  std::string mask_source;   // "model" or "box"
  double scale = 1;          // metres per object unit
  Eigen::Matrix3d object_to_world = Eigen::Matrix3d::Identity();  // rotation
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();
  std::array<Eigen::Vector3d, 8> object_corners;  // the box's, object units
};

TriangleMesh Cuboid(const std::array<Eigen::Vector3d, 8>& corners) {
  TriangleMesh mesh;
  for (const Eigen::Vector3d& corner : corners) mesh.vertices.emplace_back(corner.cast<float>());
  // LabelCloud's order: 0-3 the bottom face, 4-7 the top one above them.
  mesh.triangles = {{0, 1, 2}, {0, 2, 3}, {4, 5, 6}, {4, 6, 7}, {0, 1, 5}, {0, 5, 4},
                    {1, 2, 6}, {1, 6, 5}, {2, 3, 7}, {2, 7, 6}, {3, 0, 4}, {3, 4, 7}};
  return mesh;
}

absl::StatusOr<std::unique_ptr<Model>> MakeModel(TriangleMesh mesh) {
  auto model = std::make_unique<Model>();
  ApplyNormalization(ComputeNormalization(mesh), &mesh);
  const auto [low, high] = BoundingBox(mesh);
  model->extent = high - low;
  DMASK_ASSIGN_OR_RETURN(model->caster, RayCaster::Create(mesh));
  model->mesh = std::move(mesh);
  return model;
}

// What one image-box pair gave: a record, or the reason it was skipped.
enum class Outcome { kLabelled, kBehind, kOutside, kTruncated, kSmall, kHidden };

// The implicit noexcept move constructor reaches nlohmann::json's, whose
// reset of the moved-from value clang-tidy takes for an allocation; it
// allocates nothing.
// NOLINTNEXTLINE(bugprone-exception-escape)
struct PairResult {
  Outcome outcome = Outcome::kLabelled;
  Json record;
  std::vector<uint8_t> mask_png;  // the full-image mask, encoded: memory stays small
  double epnp_deg = 0;
  bool occlusion_known = false;
};

class Labeller {
 public:
  explicit Labeller(const LabelOptions& options) : options_(options) {}

  // Imports the models and places every box; fails on a bad box or model.
  absl::Status Prepare(const std::vector<LabelScene>& scenes);
  absl::StatusOr<std::vector<PairResult>> LabelImage(const LabelScene& scene, size_t scene_index,
                                                     const PosedImage& image) const;
  const std::vector<std::vector<PlacedObject>>& placed() const { return placed_; }
  std::map<std::string, const Model*> ModelsByPath() const {
    std::map<std::string, const Model*> out;
    for (const auto& objects : placed_) {
      for (const PlacedObject& object : objects) out[object.dataset_path] = object.model;
    }
    return out;
  }

 private:
  absl::StatusOr<PairResult> LabelPair(const PosedImage& image, const cv::Mat& depth,
                                       double depth_scale, const LabelledBox& box,
                                       const PlacedObject& object) const;

  const LabelOptions& options_;
  std::map<std::string, std::unique_ptr<Model>> models_;  // by source path, or a box's key
  std::vector<std::vector<PlacedObject>> placed_;         // [scene][box]
};

absl::Status Labeller::Prepare(const std::vector<LabelScene>& scenes) {
  std::set<std::string> folders;
  std::map<std::string, std::string> folder_of_source;
  for (size_t s = 0; s < scenes.size(); ++s) {
    const LabelScene& scene = scenes[s];
    std::vector<PlacedObject> objects;
    for (size_t b = 0; b < scene.boxes.size(); ++b) {
      const LabelledBox& box = scene.boxes[b];
      const std::string where = absl::StrCat("scene '", scene.name, "' box ", b);
      if (!IsPix3dCategory(box.category)) {
        return absl::InvalidArgumentError(absl::StrCat(
            where, ": '", box.category, "' is not a Pix3D category (the box's \"name\")"));
      }
      PlacedObject object;
      const Eigen::Matrix3d box_from_object = BoxFromObject();
      object.object_to_world = box.Rotation() * box_from_object;
      object.centre = box.centroid;
      // The box's corners in box axes, then in object axes (metres).
      std::array<Eigen::Vector3d, 8> corners = box.Corners();
      for (Eigen::Vector3d& corner : corners) {
        corner = object.object_to_world.transpose() * (corner - box.centroid);
      }
      std::string key = box.model;
      if (box.model.empty()) {
        key = absl::StrCat("box:", s, ":", b);
        object.scale = 0.5 * box.dimensions.norm();
        object.mask_source = "box";
      } else {
        object.mask_source = "model";
      }
      auto found = models_.find(key);
      if (found == models_.end()) {
        TriangleMesh mesh;
        if (box.model.empty()) {
          mesh = Cuboid(corners);
        } else {
          absl::StatusOr<ImportedMesh> imported = ImportMeshFile(box.model, options_.import);
          if (!imported.ok()) {
            return absl::Status(imported.status().code(),
                                absl::StrCat(where, ": the model: ", imported.status().message()));
          }
          mesh = std::move(imported->mesh);
        }
        DMASK_ASSIGN_OR_RETURN(std::unique_ptr<Model> model, MakeModel(std::move(mesh)));
        found = models_.emplace(key, std::move(model)).first;
      }
      object.model = found->second.get();
      if (!box.model.empty()) {
        // The model's box, in box axes, against the annotated one.
        const Eigen::Vector3d extent = box_from_object.cwiseAbs() * object.model->extent;
        object.scale = (box.dimensions.array() / extent.array().max(1e-9)).mean();
      }
      for (Eigen::Vector3d& corner : corners) corner /= object.scale;
      object.object_corners = corners;
      // One dataset folder per model file (or per box without one).
      std::string& folder = folder_of_source[absl::StrCat(box.category, "|", key)];
      if (folder.empty()) {
        const std::string stem =
            box.model.empty() ? absl::StrCat("box_", scene.name, "_", b)
                              : box.model.substr(box.model.find_last_of('/') == std::string::npos
                                                     ? 0
                                                     : box.model.find_last_of('/') + 1);
        folder = FolderNameFor(stem);
        for (int k = 2; !folders.insert(box.category + "/" + folder).second; ++k) {
          folder = absl::StrCat(FolderNameFor(stem), "_", k);
        }
      }
      object.dataset_path = absl::StrCat("model/", box.category, "/", folder, "/model.obj");
      objects.push_back(std::move(object));
    }
    placed_.push_back(std::move(objects));
  }
  return absl::OkStatus();
}

absl::StatusOr<PairResult> Labeller::LabelPair(const PosedImage& image, const cv::Mat& depth,
                                               double depth_scale, const LabelledBox& box,
                                               const PlacedObject& object) const {
  PairResult result;
  const Intrinsics& in = image.intrinsics;
  // 1-2. Corners into the camera, projected and clipped.
  std::vector<cv::Point3d> object_points;
  std::vector<cv::Point2d> image_points;
  double x0 = 1e18, y0 = 1e18, x1 = -1e18, y1 = -1e18;
  const std::array<Eigen::Vector3d, 8> world_corners = box.Corners();
  for (int k = 0; k < 8; ++k) {
    const Eigen::Vector3d camera = image.rotation * world_corners[k] + image.translation;
    if (camera.z() < options_.near_m) {
      result.outcome = Outcome::kBehind;
      return result;
    }
    const double u = in.fx * camera.x() / camera.z() + in.cx;
    const double v = in.fy * camera.y() / camera.z() + in.cy;
    image_points.emplace_back(u, v);
    const Eigen::Vector3d& p = object.object_corners[k];
    object_points.emplace_back(p.x(), p.y(), p.z());
    x0 = std::min(x0, u), y0 = std::min(y0, v), x1 = std::max(x1, u), y1 = std::max(y1, v);
  }
  const double cx0 = std::max(0.0, x0), cy0 = std::max(0.0, y0);
  const double cx1 = std::min<double>(in.width, x1), cy1 = std::min<double>(in.height, y1);
  if (cx1 <= cx0 || cy1 <= cy0) {
    result.outcome = Outcome::kOutside;
    return result;
  }
  const double truncation = 1.0 - (cx1 - cx0) * (cy1 - cy0) / ((x1 - x0) * (y1 - y0));
  if (truncation > options_.max_truncation) {
    result.outcome = Outcome::kTruncated;
    return result;
  }
  if (std::min(cx1 - cx0, cy1 - cy0) < options_.min_box_pixels) {
    result.outcome = Outcome::kSmall;
    return result;
  }
  // 3. EPnP, and the pose composed from the two transforms.
  const cv::Matx33d k_matrix(in.fx, 0, in.cx, 0, in.fy, in.cy, 0, 0, 1);
  cv::Vec3d rvec, tvec;
  cv::solvePnP(object_points, image_points, k_matrix, cv::noArray(), rvec, tvec, false,
               cv::SOLVEPNP_EPNP);
  cv::Matx33d r_cv;
  cv::Rodrigues(rvec, r_cv);
  Eigen::Matrix3d epnp_rotation;
  cv::cv2eigen(r_cv, epnp_rotation);
  const Eigen::Vector3d epnp_translation(tvec[0], tvec[1], tvec[2]);
  const Eigen::Matrix3d direct_rotation = image.rotation * object.object_to_world;
  result.epnp_deg =
      Eigen::AngleAxisd(epnp_rotation * direct_rotation.transpose()).angle() / kDegrees;
  Extrinsics extrinsics;
  extrinsics.rotation = Pix3dFromColmap() * epnp_rotation;
  extrinsics.translation = Pix3dFromColmap() * epnp_translation;
  const ViewAngles angles = AnglesFromExtrinsics(extrinsics.rotation, extrinsics.translation);
  // 4. The model at that pose, over the clipped box, against the depth image.
  const int rx0 = static_cast<int>(std::floor(cx0)), ry0 = static_cast<int>(std::floor(cy0));
  const int rx1 = static_cast<int>(std::ceil(cx1)), ry1 = static_cast<int>(std::ceil(cy1));
  Intrinsics window = in;
  window.width = rx1 - rx0;
  window.height = ry1 - ry0;
  window.cx = in.cx - rx0;
  window.cy = in.cy - ry0;
  DMASK_ASSIGN_OR_RETURN(
      const RenderedImages rendered,
      object.model->caster->Render(CameraFromExtrinsics(extrinsics), window, true));
  cv::Mat1b mask = cv::Mat1b::zeros(in.height, in.width);
  int silhouette = 0, visible = 0;
  bool touches_border = false;
  result.occlusion_known = !depth.empty();
  for (int r = 0; r < window.height; ++r) {
    for (int c = 0; c < window.width; ++c) {
      if (rendered.silhouette(r, c) == 0) continue;
      ++silhouette;
      const int row = r + ry0, col = c + rx0;
      touches_border =
          touches_border || row == 0 || col == 0 || row == in.height - 1 || col == in.width - 1;
      if (!depth.empty()) {
        const double model_depth = rendered.depth(r, c) * object.scale;
        const double reading = depth.at<uint16_t>(row, col) * depth_scale;
        const double tolerance = options_.depth_tolerance_m + 0.01 * model_depth;
        if (reading > 0 && reading < model_depth - tolerance) continue;
      }
      mask(row, col) = 255;
      ++visible;
    }
  }
  if (visible < options_.min_visible_pixels) {
    result.outcome = silhouette < options_.min_visible_pixels ? Outcome::kSmall : Outcome::kHidden;
    return result;
  }
  const double hidden = 1.0 - static_cast<double>(visible) / silhouette;
  if (hidden > options_.max_occlusion) {
    result.outcome = Outcome::kHidden;
    return result;
  }
  const cv::Rect bbox = cv::boundingRect(mask);
  Json corners2d = Json::array();
  for (const cv::Point2d& point : image_points) corners2d.push_back({point.x, point.y});
  const Eigen::Vector3d centre = -extrinsics.rotation.transpose() * extrinsics.translation;
  const Eigen::Matrix3d& m = extrinsics.rotation;
  DMASK_ASSIGN_OR_RETURN(result.mask_png, EncodeImageBytes(".png", mask));
  result.record = {
      {"img_size", {in.width, in.height}},
      {"focal_length", FocalPixelsToMm(in.fx, in.width, in.height)},
      {"K", {in.fx, in.cx, in.cy}},
      {"fy", in.fy},
      {"bbox", {bbox.x, bbox.y, bbox.x + bbox.width, bbox.y + bbox.height}},
      {"box2d", {cx0, cy0, cx1, cy1}},
      {"corners2d", corners2d},
      {"rot_mat",
       {{m(0, 0), m(0, 1), m(0, 2)}, {m(1, 0), m(1, 1), m(1, 2)}, {m(2, 0), m(2, 1), m(2, 2)}}},
      {"trans_mat",
       {extrinsics.translation.x(), extrinsics.translation.y(), extrinsics.translation.z()}},
      {"cam_position", {centre.x(), centre.y(), centre.z()}},
      {"inplane_rotation", angles.inplane_deg * kDegrees},
      {"azimuth", angles.azimuth_deg},
      {"elevation", angles.elevation_deg},
      {"inplane", angles.inplane_deg},
      {"truncated", touches_border},
      {"truncation", truncation},
      {"occluded", hidden > 0.2},
      {"slightly_occluded", hidden > 0.02 && hidden <= 0.2},
      {"visible_fraction", 1.0 - hidden},
      {"occlusion_known", result.occlusion_known},
      {"epnp_deviation_deg", result.epnp_deg},
      {"mask_source", object.mask_source},
  };
  return result;
}

absl::StatusOr<std::vector<PairResult>> Labeller::LabelImage(const LabelScene& scene,
                                                             size_t scene_index,
                                                             const PosedImage& image) const {
  cv::Mat depth;
  if (!image.depth_path.empty()) {
    DMASK_ASSIGN_OR_RETURN(depth, ReadImage(image.depth_path, cv::IMREAD_ANYDEPTH));
    if (depth.type() != CV_16UC1 || depth.cols != image.intrinsics.width ||
        depth.rows != image.intrinsics.height) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s: a depth image must be 16-bit, one channel, %dx%d like its camera",
                          image.depth_path, image.intrinsics.width, image.intrinsics.height));
    }
  }
  std::vector<PairResult> results;
  for (size_t b = 0; b < scene.boxes.size(); ++b) {
    DMASK_ASSIGN_OR_RETURN(PairResult result, LabelPair(image, depth, scene.images.depth_scale,
                                                        scene.boxes[b], placed_[scene_index][b]));
    results.push_back(std::move(result));
  }
  return results;
}

// Hard-links `from` to `to` (the photographs stay one file), copying across
// file systems.
absl::Status LinkOrCopy(const std::string& from, const std::string& to) {
  ::unlink(to.c_str());
  if (::link(from.c_str(), to.c_str()) == 0) return absl::OkStatus();
  DMASK_ASSIGN_OR_RETURN(const std::string bytes, ReadFile(from));
  return WriteFileAtomically(to, bytes);
}

uint64_t SeededHash(uint64_t seed, const std::string& text) {
  return Checksum64(text.data(), text.size()) ^ (seed * 0x9E3779B97F4A7C15ull);
}

std::string Extension(const std::string& path) {
  const size_t dot = path.find_last_of('.'), slash = path.find_last_of('/');
  return dot == std::string::npos || (slash != std::string::npos && dot < slash) ? ".jpg"
                                                                                 : path.substr(dot);
}

}  // namespace

absl::Status LabelOptions::Check() const {
  if (out.empty()) return absl::InvalidArgumentError("labelling needs --out DIR");
  auto share = [](double p) { return p >= 0 && p <= 1; };
  if (!share(max_truncation) || !share(max_occlusion) || !share(test_images) ||
      !share(test_models)) {
    return absl::InvalidArgumentError(
        "max truncation, max occlusion and the test shares must lie in [0, 1]");
  }
  if (!(near_m > 0 && near_m <= kMaxNearM)) {
    return absl::InvalidArgumentError(absl::StrCat("near must be in (0, ", kMaxNearM, "] m"));
  }
  if (!(depth_tolerance_m >= 0 && depth_tolerance_m <= kMaxDepthToleranceM)) {
    return absl::InvalidArgumentError(
        absl::StrCat("the depth tolerance must be in 0..", kMaxDepthToleranceM, " m"));
  }
  if (min_box_pixels < 1 || min_box_pixels > kMaxBoxPixels || min_visible_pixels < 1 ||
      min_visible_pixels > kMaxVisiblePixels) {
    return absl::InvalidArgumentError(absl::StrCat("the smallest box must be 1..", kMaxBoxPixels,
                                                   " pixels, the smallest mask 1..",
                                                   kMaxVisiblePixels));
  }
  return import.Check();
}

absl::StatusOr<LabelSummary> RunLabel(const std::vector<LabelScene>& scenes,
                                      const LabelOptions& options) {
  DMASK_RETURN_IF_ERROR(options.Check());
  const auto start = std::chrono::steady_clock::now();
  Labeller labeller(options);
  DMASK_RETURN_IF_ERROR(labeller.Prepare(scenes));

  struct Job {
    size_t scene, image;
  };
  std::vector<Job> jobs;
  for (size_t s = 0; s < scenes.size(); ++s) {
    for (size_t i = 0; i < scenes[s].images.images.size(); ++i) jobs.push_back({s, i});
  }
  std::vector<std::vector<PairResult>> results(jobs.size());
  DMASK_RETURN_IF_ERROR(ParallelForStatus(
      static_cast<int64_t>(jobs.size()), options.jobs, options.progress ? "label" : "",
      [&](int64_t k, int) -> absl::Status {
        const Job& job = jobs[static_cast<size_t>(k)];
        DMASK_ASSIGN_OR_RETURN(results[static_cast<size_t>(k)],
                               labeller.LabelImage(scenes[job.scene], job.scene,
                                                   scenes[job.scene].images.images[job.image]));
        return absl::OkStatus();
      }));

  // Records in scene, image, box order: the same dataset for any --jobs.
  const std::string& out = options.out;
  DMASK_RETURN_IF_ERROR(MakeDirectories(out));
  for (const auto& [path, model] : labeller.ModelsByPath()) {
    const std::string full = absl::StrCat(out, "/", path);
    DMASK_RETURN_IF_ERROR(MakeDirectories(full.substr(0, full.rfind('/'))));
    DMASK_RETURN_IF_ERROR(WriteObjFile(model->mesh, full));
  }
  LabelSummary summary;
  std::vector<Json> records;
  std::vector<double> strays;
  for (size_t k = 0; k < jobs.size(); ++k) {
    const LabelScene& scene = scenes[jobs[k].scene];
    const PosedImage& image = scene.images.images[jobs[k].image];
    for (size_t b = 0; b < results[k].size(); ++b) {
      PairResult& result = results[k][b];
      ++summary.pairs;
      switch (result.outcome) {
        case Outcome::kBehind:
          ++summary.behind_camera;
          continue;
        case Outcome::kOutside:
          ++summary.outside_image;
          continue;
        case Outcome::kTruncated:
          ++summary.too_truncated;
          continue;
        case Outcome::kSmall:
          ++summary.too_small;
          continue;
        case Outcome::kHidden:
          ++summary.hidden;
          continue;
        case Outcome::kLabelled:
          break;
      }
      const LabelledBox& box = scene.boxes[b];
      const PlacedObject& object = labeller.placed()[jobs[k].scene][b];
      const std::string name = absl::StrFormat("%06d", records.size());
      const std::string img =
          absl::StrCat("img/", box.category, "/", name, Extension(image.image_path));
      const std::string mask = absl::StrCat("mask/", box.category, "/", name, ".png");
      DMASK_RETURN_IF_ERROR(MakeDirectories(absl::StrCat(out, "/img/", box.category)));
      DMASK_RETURN_IF_ERROR(MakeDirectories(absl::StrCat(out, "/mask/", box.category)));
      DMASK_RETURN_IF_ERROR(LinkOrCopy(image.image_path, absl::StrCat(out, "/", img)));
      DMASK_RETURN_IF_ERROR(
          WriteFileAtomically(absl::StrCat(out, "/", mask),
                              std::string(result.mask_png.begin(), result.mask_png.end())));
      std::vector<uint8_t>().swap(result.mask_png);
      Json record = {{"index", records.size()},
                     {"img", img},
                     {"mask", mask},
                     {"model", object.dataset_path},
                     {"category", box.category},
                     {"scene", scene.name},
                     {"source_image", image.name},
                     {"box", b}};
      record.update(result.record);
      if (!box.model.empty()) record["source_model"] = box.model;
      if (!result.occlusion_known) ++summary.occlusion_unknown;
      strays.push_back(result.epnp_deg);
      records.push_back(std::move(record));
    }
  }
  summary.labelled = static_cast<int64_t>(records.size());
  if (!strays.empty()) {
    std::sort(strays.begin(), strays.end());
    summary.epnp_median_deg = strays[strays.size() / 2];
    summary.epnp_max_deg = strays.back();
  }

  // Splits: s1 by image (all of an image's boxes on one side), s2 by model.
  std::map<std::string, std::vector<std::string>> models_by_category;
  for (const Json& record : records) {
    std::vector<std::string>& models = models_by_category[record["category"].get<std::string>()];
    const std::string model = record["model"].get<std::string>();
    if (std::find(models.begin(), models.end(), model) == models.end()) models.push_back(model);
  }
  std::set<std::string> test_models;
  for (auto& [category, models] : models_by_category) {
    std::sort(models.begin(), models.end(), [&](const std::string& a, const std::string& b) {
      return SeededHash(options.seed, a) < SeededHash(options.seed, b);
    });
    size_t held_out = static_cast<size_t>(std::lround(options.test_models * models.size()));
    if (models.size() >= 2) held_out = std::clamp<size_t>(held_out, 1, models.size() - 1);
    test_models.insert(models.begin(), models.begin() + static_cast<std::ptrdiff_t>(held_out));
  }
  std::vector<const Json*> all;
  for (const Json& record : records) all.push_back(&record);
  DMASK_RETURN_IF_ERROR(WritePix3dAnnotations(
      out, all,
      [&](const Json& record) {
        const std::string image = absl::StrCat(record["scene"].get<std::string>(), "/",
                                               record["source_image"].get<std::string>());
        return static_cast<double>(SeededHash(options.seed, image) >> 11) /
                   static_cast<double>(uint64_t{1} << 53) <
               options.test_images;
      },
      [&](const Json& record) {
        return test_models.count(record["model"].get<std::string>()) > 0;
      }));
  summary.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace dmask
