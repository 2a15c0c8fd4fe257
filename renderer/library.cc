#include "renderer/library.h"

#include <dirent.h>
#include <sys/stat.h>

#include <algorithm>
#include <map>
#include <set>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "renderer/sh3f_catalog.h"
#include "util/file.h"
#include "util/status.h"
#include "util/strings.h"

namespace dmask {

LoadedModel FinishLoad(ImportedMesh imported, const Hash128& source_hash) {
  LoadedModel model;
  model.mesh = std::move(imported.mesh);
  model.stats = imported.stats;
  model.materials = std::move(imported.materials);
  model.normalization = ComputeNormalization(model.mesh);
  ApplyNormalization(model.normalization, &model.mesh);
  model.source_hash = source_hash;
  return model;
}

namespace internal {
namespace {

bool IsDirectory(const std::string& path) {
  struct stat info {};
  return ::stat(path.c_str(), &info) == 0 && S_ISDIR(info.st_mode);
}

bool EndsWith(const std::string& text, const std::string& suffix) {
  return text.size() >= suffix.size() &&
         text.compare(text.size() - suffix.size(), suffix.size(), suffix) == 0;
}

class CatalogLibrary : public Library {
 public:
  static absl::StatusOr<std::unique_ptr<Library>> Open(const std::string& path,
                                                       const LibraryOptions& options) {
    DMASK_ASSIGN_OR_RETURN(auto catalog, Sh3fCatalog::Open(path));
    auto library = std::unique_ptr<CatalogLibrary>(new CatalogLibrary(options));
    const CategoryMap& map =
        options.category_map != nullptr ? *options.category_map : CategoryMap::Default();
    for (const auto& [id, reason] : catalog->bad_entries()) {
      library->left_out_.push_back({id, reason});
    }
    const auto& entries = catalog->entries();
    for (size_t e = 0; e < entries.size(); ++e) {
      const CatalogEntry& entry = entries[e];
      std::optional<std::string> category = map.Classify({entry.name, entry.tags, entry.category});
      if (!category) {
        if (!options.include_unmapped) {
          library->left_out_.push_back(
              {entry.id,
               absl::StrCat("no Pix3D category for '", entry.name, "' (", entry.category, ")")});
          continue;
        }
        category = "unmapped";
      }
      ModelSource model;
      model.id = entry.id;
      model.category = *category;
      model.name = entry.name;
      model.source_path = absl::StrCat(path, ":", entry.model);
      model.entry = static_cast<int>(e);
      library->models_.push_back(std::move(model));
    }
    library->catalog_ = std::move(catalog);
    return std::unique_ptr<Library>(std::move(library));
  }

  absl::StatusOr<Hash128> SourceHash(const ModelSource& model) const override {
    const CatalogEntry& entry = catalog_->entries()[static_cast<size_t>(model.entry)];
    DMASK_ASSIGN_OR_RETURN(std::string bytes,
                           catalog_->archive().Read(entry.model, options_.import.max_file_bytes));
    return HashOf(entry, bytes);
  }

  absl::StatusOr<LoadedModel> Load(const ModelSource& model) const override {
    const CatalogEntry& entry = catalog_->entries()[static_cast<size_t>(model.entry)];
    DMASK_ASSIGN_OR_RETURN(auto files,
                           catalog_->ReadEntryFiles(entry, options_.import.max_file_bytes));
    const Hash128 hash = HashOf(entry, files.at(entry.model));
    DMASK_ASSIGN_OR_RETURN(ImportedMesh imported,
                           catalog_->LoadEntry(entry, files, options_.import));
    return FinishLoad(std::move(imported), hash);
  }

 private:
  explicit CatalogLibrary(const LibraryOptions& options) : options_(options) {}

  static Hash128 HashOf(const CatalogEntry& entry, const std::string& bytes) {
    Hasher128 hasher;
    hasher.UpdateField("sh3f-v1");
    hasher.UpdateField(entry.geometry_fields);
    hasher.UpdateField(bytes);
    return hasher.Finish();
  }

  const LibraryOptions options_;
  std::unique_ptr<Sh3fCatalog> catalog_;
};

// Folders of meshes, Pix3D's layout, and single files.
class FileLibrary : public Library {
 public:
  enum class Layout { kDirectory, kPix3d, kSingleFile };

  static absl::StatusOr<std::unique_ptr<Library>> Open(const std::string& path, Layout layout,
                                                       const LibraryOptions& options) {
    auto library = std::unique_ptr<FileLibrary>(new FileLibrary(options));
    if (layout == Layout::kSingleFile) {
      const size_t slash = path.rfind('/');
      const std::string name = slash == std::string::npos ? path : path.substr(slash + 1);
      library->Add(name, path, "uncategorized");
    } else {
      std::set<std::pair<dev_t, ino_t>> visited;
      library->Walk(path, "", 0, layout, &visited);
      if (layout == Layout::kPix3d) library->ListInstancesWithoutModel();
      std::sort(library->models_.begin(), library->models_.end(),
                [](const ModelSource& a, const ModelSource& b) { return a.id < b.id; });
    }
    return std::unique_ptr<Library>(std::move(library));
  }

  absl::StatusOr<Hash128> SourceHash(const ModelSource& model) const override {
    DMASK_ASSIGN_OR_RETURN(std::string bytes,
                           ReadFile(model.source_path, options_.import.max_file_bytes));
    Hasher128 hasher;
    hasher.UpdateField("file-v1");
    hasher.UpdateField(bytes);
    return hasher.Finish();
  }

  absl::StatusOr<LoadedModel> Load(const ModelSource& model) const override {
    DMASK_ASSIGN_OR_RETURN(Hash128 hash, SourceHash(model));
    DMASK_ASSIGN_OR_RETURN(ImportedMesh imported,
                           ImportMeshFile(model.source_path, options_.import));
    return FinishLoad(std::move(imported), hash);
  }

 private:
  explicit FileLibrary(const LibraryOptions& options) : options_(options) {}

  void Add(const std::string& id, const std::string& path, const std::string& category) {
    if (!IsValidUtf8(path)) {
      left_out_.push_back({path, "path is not valid UTF-8 (model ids must be)"});
      return;
    }
    ModelSource model;
    model.id = id;
    model.category = category;
    const size_t slash = id.rfind('/');
    model.name = slash == std::string::npos ? id : id.substr(slash + 1);
    model.source_path = path;
    models_.push_back(std::move(model));
  }

  // `relative` is the path below the root ("" or "a/b/").
  void Walk(const std::string& directory, const std::string& relative, int depth, Layout layout,
            std::set<std::pair<dev_t, ino_t>>* visited) {
    struct stat info {};
    if (::stat(directory.c_str(), &info) != 0) return;
    if (!visited->insert({info.st_dev, info.st_ino}).second || depth > 64) return;
    DIR* handle = ::opendir(directory.c_str());
    if (handle == nullptr) {
      left_out_.push_back({directory, "cannot list directory"});
      return;
    }
    std::vector<std::string> names;
    while (dirent* item = ::readdir(handle)) {
      const std::string name = item->d_name;
      if (name != "." && name != "..") names.push_back(name);
    }
    ::closedir(handle);
    std::sort(names.begin(), names.end());
    for (const std::string& name : names) {
      const std::string path = absl::StrCat(directory, "/", name);
      const std::string id = absl::StrCat(relative, name);
      if (IsDirectory(path)) {
        if (layout == Layout::kPix3d && IsPix3dInstanceFolder(id))
          instance_folders_.emplace(id, false);
        Walk(path, absl::StrCat(id, "/"), depth + 1, layout, visited);
        continue;
      }
      if (layout == Layout::kPix3d) {
        AddPix3dFile(id, path);
        continue;
      }
      if (!IsMeshFileName(name)) continue;
      const size_t slash = id.find('/');
      Add(id, path, slash == std::string::npos ? "uncategorized" : id.substr(0, slash));
    }
  }

  // One file below a Pix3D root: a model, a file its model reads (materials,
  // textures), or left out with the reason. Only model/ is the library; img/,
  // mask/ and the annotations are the dataset's.
  void AddPix3dFile(const std::string& id, const std::string& path) {
    const std::vector<std::string> parts = absl::StrSplit(id, '/');
    if (parts.empty() || parts[0] != "model") return;
    const std::string& name = parts.back();
    // Materials and textures, also in an instance's subfolders: read with its model.
    if (parts.size() >= 4 && IsMeshCompanionFileName(name)) return;
    if (parts.size() != 4) {
      left_out_.push_back({id, "not at model/{category}/{instance}/FILE"});
      return;
    }
    if (IsPix3dModelFileName(name)) {
      Add(id, path, parts[1]);
      instance_folders_[absl::StrCat(parts[0], "/", parts[1], "/", parts[2])] = true;
      return;
    }
    if (absl::StartsWith(name, "voxel") && absl::EndsWith(name, ".mat")) {
      left_out_.push_back({id, "Pix3D's voxel grid, not a mesh"});
    } else if (name == "3d_keypoints.txt") {
      left_out_.push_back({id, "Pix3D's 3D keypoints, not a mesh"});
    } else if (IsMeshFileName(name)) {
      left_out_.push_back(
          {id, "a mesh, but not model.obj or model_*.obj, the names Pix3D's annotations use"});
    } else {
      left_out_.push_back({id, "not a model file"});
    }
  }

  // "model/{category}/{instance}"
  static bool IsPix3dInstanceFolder(const std::string& id) {
    const std::vector<std::string> parts = absl::StrSplit(id, '/');
    return parts.size() == 3 && parts[0] == "model";
  }

  // Instance folders with no model file at all, after the walk.
  void ListInstancesWithoutModel() {
    for (const auto& [folder, has_model] : instance_folders_) {
      if (!has_model) {
        left_out_.push_back({folder, "instance folder without model.obj or model_*.obj"});
      }
    }
  }

  const LibraryOptions options_;
  // Pix3D's "model/{category}/{instance}" folders, and whether a model file is in each.
  std::map<std::string, bool> instance_folders_;
};

}  // namespace
}  // namespace internal

bool IsPix3dModelFileName(const std::string& name) {
  if (name == "model.obj") return true;
  return name.size() > 10 && name.compare(0, 6, "model_") == 0 &&
         name.compare(name.size() - 4, 4, ".obj") == 0;
}

std::string Pix3dInstanceOf(const std::string& model_id) {
  const std::vector<std::string> parts = absl::StrSplit(model_id, '/');
  if (parts.size() != 4 || parts[0] != "model" || !IsPix3dModelFileName(parts[3])) {
    return model_id;
  }
  return absl::StrCat(parts[0], "/", parts[1], "/", parts[2]);
}

absl::StatusOr<std::unique_ptr<Library>> Library::Open(const std::string& path,
                                                       const LibraryOptions& options) {
  DMASK_RETURN_IF_ERROR(options.import.Check());
  using internal::FileLibrary;
  std::string root = path;
  while (root.size() > 1 && root.back() == '/') root.pop_back();
  struct stat info {};
  if (::stat(root.c_str(), &info) != 0) {
    return absl::NotFoundError(absl::StrCat("library '", path, "' does not exist"));
  }
  if (S_ISDIR(info.st_mode)) {
    const bool pix3d = internal::IsDirectory(absl::StrCat(root, "/model"));
    return FileLibrary::Open(
        root, pix3d ? FileLibrary::Layout::kPix3d : FileLibrary::Layout::kDirectory, options);
  }
  if (internal::EndsWith(root, ".sh3f")) {
    return internal::CatalogLibrary::Open(root, options);
  }
  if (!IsMeshFileName(root)) {
    return absl::InvalidArgumentError(
        absl::StrCat("library '", path,
                     "' is neither a folder, a .sh3f catalog nor a mesh file of a known format"));
  }
  return FileLibrary::Open(root, FileLibrary::Layout::kSingleFile, options);
}

}  // namespace dmask
