#include "scene/boxes.h"

#include <Eigen/Geometry>
#include <cmath>
#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "util/file.h"
#include "util/status.h"

namespace dmask {
namespace {

using Json = nlohmann::json;
constexpr double kDegrees = M_PI / 180.0;

absl::StatusOr<Eigen::Vector3d> Triple(const Json& object, const char* field,
                                       const std::array<const char*, 3>& keys,
                                       const std::string& where) {
  if (!object.contains(field) || !object[field].is_object()) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": \"", field, "\" is missing"));
  }
  Eigen::Vector3d value;
  for (int k = 0; k < 3; ++k) {
    const Json& part = object[field].value(keys[k], Json());
    if (!part.is_number() || !std::isfinite(part.get<double>())) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, ": ", field, ".", keys[k], " must be a finite number"));
    }
    value[k] = part.get<double>();
  }
  return value;
}

}  // namespace

Eigen::Matrix3d LabelledBox::Rotation() const {
  const Eigen::Vector3d r = rotations_deg * kDegrees;
  return (Eigen::AngleAxisd(r.z(), Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(r.y(), Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(r.x(), Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

std::array<Eigen::Vector3d, 8> LabelledBox::Corners() const {
  const Eigen::Vector3d h = 0.5 * dimensions;
  const Eigen::Matrix3d rotation = Rotation();
  const std::array<Eigen::Vector3d, 8> local = {
      Eigen::Vector3d(-h.x(), -h.y(), -h.z()), Eigen::Vector3d(-h.x(), h.y(), -h.z()),
      Eigen::Vector3d(h.x(), h.y(), -h.z()),   Eigen::Vector3d(h.x(), -h.y(), -h.z()),
      Eigen::Vector3d(-h.x(), -h.y(), h.z()),  Eigen::Vector3d(-h.x(), h.y(), h.z()),
      Eigen::Vector3d(h.x(), h.y(), h.z()),    Eigen::Vector3d(h.x(), -h.y(), h.z())};
  std::array<Eigen::Vector3d, 8> corners;
  for (int k = 0; k < 8; ++k) corners[k] = centroid + rotation * local[k];
  return corners;
}

Eigen::Matrix3d BoxFromObject() {
  Eigen::Matrix3d m;
  m << 0, 0, -1,  // box x: the object's front, −z
      -1, 0, 0,   // box y: the object's left, −x
      0, 1, 0;    // box z: up, +y
  return m;
}

absl::StatusOr<std::vector<LabelledBox>> ReadLabelCloudFile(const std::string& path,
                                                            RotationUnit unit) {
  DMASK_ASSIGN_OR_RETURN(const std::string text, ReadFile(path, size_t{1} << 28));
  const Json json = Json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (json.is_discarded() || !json.is_object() || !json.contains("objects") ||
      !json["objects"].is_array()) {
    return absl::InvalidArgumentError(
        path + ": not a LabelCloud label file (a JSON object with an \"objects\" list)");
  }
  std::vector<LabelledBox> boxes;
  for (size_t k = 0; k < json["objects"].size(); ++k) {
    const Json& object = json["objects"][k];
    const std::string where = absl::StrCat(path, ": objects[", k, "]");
    if (!object.is_object() || !object.contains("name") || !object["name"].is_string()) {
      return absl::InvalidArgumentError(where + ": \"name\" (the category) is missing");
    }
    LabelledBox box;
    box.category = object["name"].get<std::string>();
    DMASK_ASSIGN_OR_RETURN(box.centroid, Triple(object, "centroid", {"x", "y", "z"}, where));
    DMASK_ASSIGN_OR_RETURN(box.dimensions,
                           Triple(object, "dimensions", {"length", "width", "height"}, where));
    DMASK_ASSIGN_OR_RETURN(box.rotations_deg, Triple(object, "rotations", {"x", "y", "z"}, where));
    if (unit == RotationUnit::kRadians) box.rotations_deg /= kDegrees;
    if (!(box.dimensions.minCoeff() > 0)) {
      return absl::InvalidArgumentError(absl::StrCat(
          where, " ('", box.category, "'): every dimension must be positive, got length ",
          box.dimensions.x(), ", width ", box.dimensions.y(), ", height ", box.dimensions.z()));
    }
    if (object.contains("model")) {
      if (!object["model"].is_string() || object["model"].get<std::string>().empty()) {
        return absl::InvalidArgumentError(where + ": \"model\" must be a mesh file's path");
      }
      const std::string model = object["model"].get<std::string>();
      box.model = model[0] == '/' ? model : ParentFolder(path) + "/" + model;
    }
    boxes.push_back(std::move(box));
  }
  return boxes;
}

std::string LabelCloudJson(const std::vector<LabelledBox>& boxes, const std::string& cloud_path) {
  Json objects = Json::array();
  for (const LabelledBox& box : boxes) {
    Json object = {
        {"name", box.category},
        {"centroid", {{"x", box.centroid.x()}, {"y", box.centroid.y()}, {"z", box.centroid.z()}}},
        {"dimensions",
         {{"length", box.dimensions.x()},
          {"width", box.dimensions.y()},
          {"height", box.dimensions.z()}}},
        {"rotations",
         {{"x", box.rotations_deg.x()},
          {"y", box.rotations_deg.y()},
          {"z", box.rotations_deg.z()}}}};
    if (!box.model.empty()) object["model"] = box.model;
    objects.push_back(std::move(object));
  }
  const size_t slash = cloud_path.find_last_of('/');
  const std::string folder = ParentFolder(cloud_path);
  const size_t folder_slash = folder.find_last_of('/');
  return Json({{"folder",
                folder_slash == std::string::npos ? folder : folder.substr(folder_slash + 1)},
               {"filename", slash == std::string::npos ? cloud_path : cloud_path.substr(slash + 1)},
               {"path", cloud_path},
               {"objects", objects}})
             .dump(2) +
         "\n";
}

}  // namespace dmask
