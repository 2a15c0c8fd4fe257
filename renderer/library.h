#pragma once

// A library is a set of CAD models with stable ids and Pix3D categories:
//   - a SweetHome3D catalog (.sh3f): ids are the catalog ids, categories come
//     from the category map, models are turned into the Pix3D frame;
//   - a Pix3D root (a folder with model/{category}/{instance}/model.obj): ids
//     are the paths relative to the root, as pix3d.json names them. Every
//     model.obj and every per-image variant model_*.obj (Pix3D stores five
//     swivel chairs posed per photograph) is a model; voxel grids, keypoints,
//     other files and instance folders without a model file are left out with
//     the reason;
//   - any folder of meshes: ids are paths relative to it, the category is the
//     first folder level (symbolic links are followed);
//   - a single mesh file, used as it is.
// Models load normalized into the unit sphere of the geometry spec.
// Thread safe: Load() and SourceHash() may run concurrently.

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "renderer/category_map.h"
#include "renderer/mesh.h"
#include "renderer/mesh_io.h"
#include "util/hash.h"

namespace dmask {

struct ModelSource {
  std::string id;           // stable, unique within the library, UTF-8
  std::string category;     // a Pix3D category, or a folder name
  std::string name;         // human name: catalog name or file name
  std::string source_path;  // file path, or "catalog.sh3f:entry/path.obj"
  int entry = 0;            // index into the library's own table
};

// An entry found but not offered as a model, and why.
struct LeftOutModel {
  std::string where;  // id or path
  std::string reason;
};

struct LoadedModel {
  TriangleMesh mesh;  // Pix3D frame, normalized
  MeshStats stats;
  Normalization normalization;  // the last step applied (after any catalog transform)
  Hash128 source_hash;
  std::vector<SurfaceMaterial> materials;  // with LibraryOptions::import.appearance
};

struct LibraryOptions {
  // nullptr: the built-in table.
  const CategoryMap* category_map = nullptr;
  // Keep catalog entries that fit no Pix3D category (category "unmapped").
  bool include_unmapped = false;
  MeshImportOptions import;
};

class Library {
 public:
  virtual ~Library() = default;

  // Picks the backend from what `path` is (see above).
  static absl::StatusOr<std::unique_ptr<Library>> Open(const std::string& path,
                                                       const LibraryOptions& options);

  const std::vector<ModelSource>& models() const { return models_; }
  const std::vector<LeftOutModel>& left_out() const { return left_out_; }

  // Hash of everything the model's geometry depends on (source bytes and any
  // catalog transform), so an unchanged hash means unchanged D-masks.
  virtual absl::StatusOr<Hash128> SourceHash(const ModelSource& model) const = 0;
  virtual absl::StatusOr<LoadedModel> Load(const ModelSource& model) const = 0;

 protected:
  Library() = default;

  std::vector<ModelSource> models_;
  std::vector<LeftOutModel> left_out_;
};

// Pix3D's model file names: "model.obj" and the per-image "model_*.obj".
bool IsPix3dModelFileName(const std::string& name);
// The instance a model id belongs to: "model/{category}/{instance}" for a
// Pix3D model file (model.obj and its per-image variants alike), else the id
// itself. Retrieval counts the variants of one instance as one model.
std::string Pix3dInstanceOf(const std::string& model_id);

// Normalizes an imported mesh in place per the spec and returns the loaded
// model (helper shared by the backends and `dmask render`).
LoadedModel FinishLoad(ImportedMesh imported, const Hash128& source_hash);

}  // namespace dmask
