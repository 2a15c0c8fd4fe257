#include "scene/posed_images.h"

#include <Eigen/Geometry>
#include <cmath>
#include <map>
#include <sstream>
#include <tuple>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "util/file.h"
#include "util/status.h"

namespace dmask {
namespace {

using Json = nlohmann::json;
constexpr size_t kMaxPoseFileBytes = size_t{1} << 30;

std::string Join(const std::string& folder, const std::string& name) {
  return !name.empty() && name[0] == '/' ? name : folder + "/" + name;
}

std::string WithExtension(const std::string& name, const std::string& extension) {
  const size_t dot = name.find_last_of('.');
  const size_t slash = name.find_last_of('/');
  const bool has_extension =
      dot != std::string::npos && (slash == std::string::npos || dot > slash);
  return (has_extension ? name.substr(0, dot) : name) + extension;
}

bool IsFolder(const std::string& path) { return FileExists(path + "/."); }

// A rotation from a matrix or quaternion that must be one: finite, and
// orthonormal with determinant +1 within `tolerance`.
absl::Status CheckRotation(const Eigen::Matrix3d& rotation, const std::string& where) {
  if (!rotation.allFinite())
    return absl::InvalidArgumentError(where + ": the rotation is not finite");
  const double off = (rotation * rotation.transpose() - Eigen::Matrix3d::Identity()).norm();
  if (off > 1e-4 || rotation.determinant() < 0) {
    return absl::InvalidArgumentError(
        absl::StrFormat("%s: the rotation is not a rotation (|R·Rᵀ − I| = %.3g, det %.3f)", where,
                        off, rotation.determinant()));
  }
  return absl::OkStatus();
}

absl::Status CheckImage(const PosedImage& image, const std::string& where) {
  DMASK_RETURN_IF_ERROR(CheckRotation(image.rotation, where));
  if (!image.translation.allFinite()) {
    return absl::InvalidArgumentError(where + ": the translation is not finite");
  }
  if (absl::Status status = image.intrinsics.Check(); !status.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": ", status.message()));
  }
  if (!FileExists(image.image_path)) {
    return absl::NotFoundError(
        absl::StrCat(where, ": the image '", image.image_path, "' does not exist"));
  }
  if (!image.depth_path.empty() && !FileExists(image.depth_path)) {
    return absl::NotFoundError(
        absl::StrCat(where, ": the depth image '", image.depth_path, "' does not exist"));
  }
  return absl::OkStatus();
}

// cameras.txt: CAMERA_ID MODEL WIDTH HEIGHT PARAMS...
absl::StatusOr<std::map<int64_t, Intrinsics>> ReadColmapCameras(const std::string& path) {
  DMASK_ASSIGN_OR_RETURN(const std::string text, ReadFile(path, kMaxPoseFileBytes));
  std::map<int64_t, Intrinsics> cameras;
  std::istringstream lines(text);
  std::string line;
  for (int number = 1; std::getline(lines, line); ++number) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream fields(line);
    int64_t id = 0;
    std::string model;
    Intrinsics intrinsics;
    std::vector<double> params;
    fields >> id >> model >> intrinsics.width >> intrinsics.height;
    for (double value; fields >> value;) params.push_back(value);
    const std::string where = absl::StrCat(path, ":", number);
    if (fields.fail() && !fields.eof()) {
      return absl::InvalidArgumentError(where + ": expected CAMERA_ID MODEL WIDTH HEIGHT PARAMS");
    }
    if (model == "PINHOLE" && params.size() == 4) {
      std::tie(intrinsics.fx, intrinsics.fy, intrinsics.cx, intrinsics.cy) =
          std::make_tuple(params[0], params[1], params[2], params[3]);
    } else if (model == "SIMPLE_PINHOLE" && params.size() == 3) {
      std::tie(intrinsics.fx, intrinsics.cx, intrinsics.cy) =
          std::make_tuple(params[0], params[1], params[2]);
      intrinsics.fy = intrinsics.fx;
    } else {
      return absl::InvalidArgumentError(absl::StrCat(
          where, ": camera model ", model, " with ", params.size(),
          " parameters; PINHOLE (fx fy cx cy) and SIMPLE_PINHOLE (f cx cy) are read (undistort "
          "the images first, as COLMAP's image_undistorter does)"));
    }
    if (absl::Status status = intrinsics.Check(); !status.ok()) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": ", status.message()));
    }
    if (!cameras.emplace(id, intrinsics).second) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": camera ", id, " is given twice"));
    }
  }
  return cameras;
}

absl::StatusOr<PosedImageSet> ReadColmap(const std::string& model_dir,
                                         const PoseReadOptions& options) {
  DMASK_ASSIGN_OR_RETURN(const auto cameras, ReadColmapCameras(model_dir + "/cameras.txt"));
  const std::string images_txt = model_dir + "/images.txt";
  DMASK_ASSIGN_OR_RETURN(const std::string text, ReadFile(images_txt, kMaxPoseFileBytes));
  // COLMAP's layout: project/images and project/sparse (or sparse/0).
  std::string images_dir = options.images_dir, depth_dir = options.depth_dir;
  if (images_dir.empty()) {
    const std::string project = ParentFolder(model_dir);
    if (IsFolder(project + "/images")) {
      images_dir = project + "/images";
    } else if (IsFolder(ParentFolder(project) + "/images")) {  // sparse/0
      images_dir = ParentFolder(project) + "/images";
    } else {
      images_dir = project;
    }
  }
  if (depth_dir.empty() && IsFolder(ParentFolder(images_dir) + "/depth")) {
    depth_dir = ParentFolder(images_dir) + "/depth";
  }
  PosedImageSet set;
  set.depth_scale = options.depth_scale;
  std::istringstream lines(text);
  std::string line;
  bool points_line = false;  // each image line is followed by its 2D points
  for (int number = 1; std::getline(lines, line); ++number) {
    if (!line.empty() && line[0] == '#') continue;
    if (points_line) {
      points_line = false;
      continue;
    }
    if (line.empty()) continue;
    const std::string where = absl::StrCat(images_txt, ":", number);
    std::istringstream fields(line);
    int64_t image_id = 0, camera_id = 0;
    double qw, qx, qy, qz, tx, ty, tz;
    std::string name;
    fields >> image_id >> qw >> qx >> qy >> qz >> tx >> ty >> tz >> camera_id;
    std::getline(fields >> std::ws, name);
    if (fields.bad() || name.empty()) {
      return absl::InvalidArgumentError(where +
                                        ": expected IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME");
    }
    points_line = true;
    const auto camera = cameras.find(camera_id);
    if (camera == cameras.end()) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": image '", name, "' names camera ",
                                                     camera_id,
                                                     ", which cameras.txt does not hold"));
    }
    const Eigen::Quaterniond quaternion(qw, qx, qy, qz);
    if (!std::isfinite(quaternion.norm()) || std::abs(quaternion.norm() - 1) > 1e-3) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s: image '%s': the quaternion has norm %g, not 1", where, name, quaternion.norm()));
    }
    PosedImage image;
    image.name = name;
    image.image_path = Join(images_dir, name);
    if (!depth_dir.empty()) image.depth_path = Join(depth_dir, WithExtension(name, ".png"));
    image.intrinsics = camera->second;
    image.rotation = quaternion.normalized().toRotationMatrix();
    image.translation = Eigen::Vector3d(tx, ty, tz);
    DMASK_RETURN_IF_ERROR(CheckImage(image, absl::StrCat(where, ": image '", name, "'")));
    set.images.push_back(std::move(image));
  }
  if (set.images.empty()) return absl::InvalidArgumentError(images_txt + " holds no image");
  return set;
}

absl::StatusOr<Eigen::Matrix3d> MatrixFrom(const Json& value) {
  Eigen::Matrix3d m;
  if (!value.is_array() || value.size() != 3) return absl::InvalidArgumentError("not 3x3");
  for (int r = 0; r < 3; ++r) {
    if (!value[r].is_array() || value[r].size() != 3) return absl::InvalidArgumentError("not 3x3");
    for (int c = 0; c < 3; ++c) {
      if (!value[r][c].is_number()) return absl::InvalidArgumentError("not numbers");
      m(r, c) = value[r][c].get<double>();
    }
  }
  return m;
}

absl::StatusOr<PosedImageSet> ReadEngine(const std::string& path) {
  DMASK_ASSIGN_OR_RETURN(const std::string text, ReadFile(path, kMaxPoseFileBytes));
  const Json json = Json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (json.is_discarded() || !json.is_object() || !json.contains("images") ||
      !json["images"].is_array()) {
    return absl::InvalidArgumentError(
        path + ": not a pose file (a JSON object with an \"images\" list, or a COLMAP folder)");
  }
  const std::string base = ParentFolder(path);
  PosedImageSet set;
  set.depth_scale = json.value("depth_scale", set.depth_scale);
  if (!(set.depth_scale > 0) || !std::isfinite(set.depth_scale)) {
    return absl::InvalidArgumentError(path + ": depth_scale must be a positive number");
  }
  for (size_t k = 0; k < json["images"].size(); ++k) {
    const Json& entry = json["images"][k];
    const std::string where = absl::StrCat(path, ": images[", k, "]");
    PosedImage image;
    try {
      image.name = entry.at("name").get<std::string>();
      image.image_path = Join(base, entry.at("image").get<std::string>());
      if (entry.contains("depth")) image.depth_path = Join(base, entry["depth"].get<std::string>());
      image.intrinsics.width = entry.at("width").get<int>();
      image.intrinsics.height = entry.at("height").get<int>();
      image.intrinsics.fx = entry.at("fx").get<double>();
      image.intrinsics.fy = entry.at("fy").get<double>();
      image.intrinsics.cx = entry.at("cx").get<double>();
      image.intrinsics.cy = entry.at("cy").get<double>();
      const Json& t = entry.at("translation");
      if (!t.is_array() || t.size() != 3) throw std::invalid_argument("translation");
      image.translation =
          Eigen::Vector3d(t[0].get<double>(), t[1].get<double>(), t[2].get<double>());
    } catch (const std::exception&) {
      return absl::InvalidArgumentError(
          where +
          ": needs name, image, width, height, fx, fy, cx, cy, rotation (3x3) and "
          "translation (3 numbers)");
    }
    absl::StatusOr<Eigen::Matrix3d> rotation = MatrixFrom(entry.value("rotation", Json()));
    if (!rotation.ok()) return absl::InvalidArgumentError(where + ": rotation must be 3x3 numbers");
    image.rotation = *rotation;
    DMASK_RETURN_IF_ERROR(CheckImage(image, absl::StrCat(where, " ('", image.name, "')")));
    set.images.push_back(std::move(image));
  }
  if (set.images.empty()) return absl::InvalidArgumentError(path + " holds no image");
  return set;
}

std::string Relative(const std::string& path, const std::string& base) {
  const std::string prefix = base + "/";
  return path.compare(0, prefix.size(), prefix) == 0 ? path.substr(prefix.size()) : path;
}

}  // namespace

CameraFrame PosedImage::Frame() const {
  CameraFrame frame;
  frame.position = Centre();
  frame.right = rotation.row(0).transpose();
  frame.up = -rotation.row(1).transpose();
  frame.forward = rotation.row(2).transpose();
  return frame;
}

PosedImage PosedImage::FromFrame(const CameraFrame& frame) {
  PosedImage image;
  image.rotation.row(0) = frame.right.transpose();
  image.rotation.row(1) = -frame.up.transpose();
  image.rotation.row(2) = frame.forward.transpose();
  image.translation = -image.rotation * frame.position;
  return image;
}

absl::Status PoseReadOptions::Check() const {
  if (!(depth_scale >= kMinDepthScale && depth_scale <= kMaxDepthScale)) {
    return absl::InvalidArgumentError(absl::StrCat("depth scale must be in ", kMinDepthScale, "..",
                                                   kMaxDepthScale, " metres per unit"));
  }
  return absl::OkStatus();
}

absl::StatusOr<PosedImageSet> ReadPosedImages(const std::string& path,
                                              const PoseReadOptions& options) {
  DMASK_RETURN_IF_ERROR(options.Check());
  if (IsFolder(path)) {
    if (!FileExists(path + "/images.txt") || !FileExists(path + "/cameras.txt")) {
      return absl::NotFoundError(path +
                                 ": a pose folder must hold COLMAP's cameras.txt and images.txt");
    }
    return ReadColmap(path, options);
  }
  if (!FileExists(path)) return absl::NotFoundError(absl::StrCat("no pose file '", path, "'"));
  const size_t slash = path.find_last_of('/');
  if (path.substr(slash == std::string::npos ? 0 : slash + 1) == "images.txt") {
    return ReadColmap(ParentFolder(path), options);
  }
  return ReadEngine(path);
}

absl::Status WriteColmapText(const PosedImageSet& set, const std::string& folder) {
  DMASK_RETURN_IF_ERROR(MakeDirectories(folder));
  std::vector<Intrinsics> cameras;
  std::string images =
      "# IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME, then an empty points line\n";
  for (size_t k = 0; k < set.images.size(); ++k) {
    const PosedImage& image = set.images[k];
    const Intrinsics& in = image.intrinsics;
    size_t camera = 0;
    while (camera < cameras.size() &&
           std::tie(cameras[camera].width, cameras[camera].height, cameras[camera].fx,
                    cameras[camera].fy, cameras[camera].cx, cameras[camera].cy) !=
               std::tie(in.width, in.height, in.fx, in.fy, in.cx, in.cy)) {
      ++camera;
    }
    if (camera == cameras.size()) cameras.push_back(in);
    Eigen::Quaterniond q(image.rotation);
    if (q.w() < 0) q.coeffs() = -q.coeffs();
    absl::StrAppendFormat(&images, "%d %.12g %.12g %.12g %.12g %.12g %.12g %.12g %d %s\n\n", k + 1,
                          q.w(), q.x(), q.y(), q.z(), image.translation.x(), image.translation.y(),
                          image.translation.z(), camera + 1, image.name);
  }
  std::string text = "# CAMERA_ID MODEL WIDTH HEIGHT PARAMS[]\n";
  for (size_t c = 0; c < cameras.size(); ++c) {
    absl::StrAppendFormat(&text, "%d PINHOLE %d %d %.12g %.12g %.12g %.12g\n", c + 1,
                          cameras[c].width, cameras[c].height, cameras[c].fx, cameras[c].fy,
                          cameras[c].cx, cameras[c].cy);
  }
  DMASK_RETURN_IF_ERROR(WriteFileAtomically(folder + "/cameras.txt", text));
  return WriteFileAtomically(folder + "/images.txt", images);
}

nlohmann::json PosedImagesJson(const PosedImageSet& set, const std::string& base) {
  Json images = Json::array();
  for (const PosedImage& image : set.images) {
    const Eigen::Matrix3d& r = image.rotation;
    Json entry = {
        {"name", image.name},
        {"image", Relative(image.image_path, base)},
        {"width", image.intrinsics.width},
        {"height", image.intrinsics.height},
        {"fx", image.intrinsics.fx},
        {"fy", image.intrinsics.fy},
        {"cx", image.intrinsics.cx},
        {"cy", image.intrinsics.cy},
        {"rotation",
         {{r(0, 0), r(0, 1), r(0, 2)}, {r(1, 0), r(1, 1), r(1, 2)}, {r(2, 0), r(2, 1), r(2, 2)}}},
        {"translation", {image.translation.x(), image.translation.y(), image.translation.z()}}};
    if (!image.depth_path.empty()) entry["depth"] = Relative(image.depth_path, base);
    images.push_back(std::move(entry));
  }
  return {{"depth_scale", set.depth_scale}, {"images", images}};
}

}  // namespace dmask
