#include "renderer/sh3f_catalog.h"

#include <cmath>
#include <cstdlib>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "renderer/java_properties.h"
#include "util/status.h"

namespace dmask {
namespace {

constexpr char kPropertiesName[] = "PluginFurnitureCatalog.properties";

bool ParsePositive(const std::string& text, double* value) {
  return absl::SimpleAtod(text, value) && std::isfinite(*value) && *value > 0;
}

}  // namespace

absl::StatusOr<std::unique_ptr<Sh3fCatalog>> Sh3fCatalog::Open(const std::string& path) {
  DMASK_ASSIGN_OR_RETURN(auto archive, ZipArchive::Open(path));
  auto text = archive->Read(kPropertiesName, 64 << 20);
  if (!text.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("'", path, "' is not a SweetHome3D catalog: ", text.status().message()));
  }
  const std::map<std::string, std::string> properties = ParseJavaProperties(*text);
  auto catalog = std::unique_ptr<Sh3fCatalog>(new Sh3fCatalog());
  catalog->archive_ = std::move(archive);
  auto get = [&](const std::string& key, int index) -> std::string {
    auto it = properties.find(absl::StrCat(key, "#", index));
    return it == properties.end() ? std::string() : it->second;
  };
  std::vector<int> indices;
  for (const auto& [key, value] : properties) {
    if (key.rfind("id#", 0) != 0) continue;
    int index = 0;
    if (absl::SimpleAtoi(key.substr(3), &index)) indices.push_back(index);
  }
  std::sort(indices.begin(), indices.end());
  for (const int index : indices) {
    CatalogEntry entry;
    entry.index = index;
    entry.id = get("id", index);
    entry.name = get("name", index);
    entry.tags = get("tags", index);
    entry.category = get("category", index);
    entry.model = NormalizeZipPath(get("model", index));
    entry.creator = get("creator", index);
    const std::string where = absl::StrCat("entry #", index, " ('", entry.id, "') of '", path, "'");
    if (entry.model.empty()) {
      catalog->bad_entries_.emplace_back(entry.id, absl::StrCat(where, " names no model"));
      continue;
    }
    if (!ParsePositive(get("width", index), &entry.width) ||
        !ParsePositive(get("height", index), &entry.height) ||
        !ParsePositive(get("depth", index), &entry.depth)) {
      catalog->bad_entries_.emplace_back(
          entry.id, absl::StrCat(where, " has a missing or non-positive width, height or depth"));
      continue;
    }
    const std::string rotation_text = get("modelRotation", index);
    if (!rotation_text.empty()) {
      std::vector<std::string> numbers = absl::StrSplit(rotation_text, ' ', absl::SkipWhitespace());
      Eigen::Matrix3d rotation;
      bool valid = numbers.size() == 9;
      for (size_t k = 0; valid && k < 9; ++k) {
        double value = 0;
        valid = absl::SimpleAtod(numbers[k], &value) && std::isfinite(value);
        rotation(static_cast<int>(k / 3), static_cast<int>(k % 3)) = value;
      }
      if (!valid) {
        catalog->bad_entries_.emplace_back(
            entry.id, absl::StrCat(where, " has a modelRotation that is not 9 numbers: '",
                                   rotation_text, "'"));
        continue;
      }
      entry.model_rotation = rotation;
    }
    entry.geometry_fields =
        absl::StrCat(entry.model, "|", get("width", index), "|", get("height", index), "|",
                     get("depth", index), "|", rotation_text);
    catalog->entries_.push_back(std::move(entry));
  }
  return catalog;
}

void ApplyCatalogTransform(const CatalogEntry& entry, TriangleMesh* mesh) {
  if (entry.model_rotation) {
    const Eigen::Matrix3f rotation = entry.model_rotation->cast<float>();
    for (Eigen::Vector3f& vertex : mesh->vertices) vertex = rotation * vertex;
  }
  const auto [low, high] = BoundingBox(*mesh);
  const Eigen::Vector3d center = 0.5 * (low + high);
  const Eigen::Vector3d extent = high - low;
  const Eigen::Vector3d target(entry.width, entry.height, entry.depth);
  Eigen::Vector3d scale;
  for (int axis = 0; axis < 3; ++axis) {
    scale[axis] = extent[axis] > 0 ? target[axis] / extent[axis] : 1.0;
  }
  // The 180-degree turn about y takes SweetHome3D's front (+z) to Pix3D's (-z).
  const Eigen::Vector3d turn(-1.0, 1.0, -1.0);
  for (Eigen::Vector3f& vertex : mesh->vertices) {
    const Eigen::Vector3d stretched = (vertex.cast<double>() - center).cwiseProduct(scale);
    vertex = stretched.cwiseProduct(turn).cast<float>();
  }
}

absl::StatusOr<std::map<std::string, std::string>> Sh3fCatalog::ReadEntryFiles(
    const CatalogEntry& entry, uint64_t max_bytes) const {
  if (!archive_->Contains(entry.model)) {
    return absl::NotFoundError(absl::StrCat("catalog entry '", entry.id,
                                            "' points to a missing model '", path(), ":",
                                            entry.model, "'"));
  }
  // Multi-part models keep their side files (MTL, textures) in their folder.
  std::map<std::string, std::string> files;
  const size_t slash = entry.model.rfind('/');
  std::vector<std::string> names;
  if (slash != std::string::npos) names = archive_->List(entry.model.substr(0, slash));
  if (names.empty()) names.push_back(entry.model);
  for (const std::string& name : names) {
    DMASK_ASSIGN_OR_RETURN(files[name], archive_->Read(name, max_bytes));
  }
  return files;
}

absl::StatusOr<ImportedMesh> Sh3fCatalog::LoadEntry(const CatalogEntry& entry,
                                                    const std::map<std::string, std::string>& files,
                                                    const MeshImportOptions& options) const {
  DMASK_ASSIGN_OR_RETURN(
      ImportedMesh imported,
      ImportMeshFromFiles(files, entry.model, absl::StrCat(path(), ":", entry.model), options));
  ApplyCatalogTransform(entry, &imported.mesh);
  return imported;
}

}  // namespace dmask
