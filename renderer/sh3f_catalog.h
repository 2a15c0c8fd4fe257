#pragma once

// SweetHome3D furniture catalogs (.sh3f): a zip holding
// PluginFurnitureCatalog.properties and the models it names.

#include <Eigen/Core>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "renderer/mesh_io.h"
#include "renderer/zip_archive.h"

namespace dmask {

struct CatalogEntry {
  int index = 0;   // the N of "id#N"
  std::string id;  // "Scopia#kids_desk_chair"
  std::string name;
  std::string tags;      // comma separated
  std::string category;  // SweetHome3D's category
  std::string model;     // entry path inside the zip
  std::string creator;
  double width = 0, height = 0, depth = 0;  // centimetres; x, y, z
  std::optional<Eigen::Matrix3d> model_rotation;
  std::string geometry_fields;  // the raw text of what the transform reads
};

class Sh3fCatalog {
 public:
  static absl::StatusOr<std::unique_ptr<Sh3fCatalog>> Open(const std::string& path);

  const std::string& path() const { return archive_->path(); }
  const ZipArchive& archive() const { return *archive_; }
  const std::vector<CatalogEntry>& entries() const { return entries_; }
  // Entries that could not be read (bad numbers, no model), with reasons.
  const std::vector<std::pair<std::string, std::string>>& bad_entries() const {
    return bad_entries_;
  }

  // The entry's model file and its side files, by entry path.
  absl::StatusOr<std::map<std::string, std::string>> ReadEntryFiles(const CatalogEntry& entry,
                                                                    uint64_t max_bytes) const;
  // The entry's mesh, from ReadEntryFiles(), in the Pix3D frame
  // (modelRotation, stretch to the catalog's width/height/depth, 180 degrees
  // about y), not yet normalized.
  absl::StatusOr<ImportedMesh> LoadEntry(const CatalogEntry& entry,
                                         const std::map<std::string, std::string>& files,
                                         const MeshImportOptions& options) const;

 private:
  std::unique_ptr<ZipArchive> archive_;
  std::vector<CatalogEntry> entries_;
  std::vector<std::pair<std::string, std::string>> bad_entries_;
};

// Applies a catalog entry's transform to a mesh in the model file's frame.
void ApplyCatalogTransform(const CatalogEntry& entry, TriangleMesh* mesh);

}  // namespace dmask
