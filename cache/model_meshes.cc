#include "cache/model_meshes.h"

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "util/status.h"

namespace dmask {

absl::StatusOr<std::shared_ptr<const ModelMesh>> ModelMeshes::Get(const CachedModel& model) {
  const std::string key = absl::StrCat(model.id, "@", model.source_hash.ToHex());
  {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto found = std::find_if(recent_.begin(), recent_.end(),
                                    [&](const auto& entry) { return entry.first == key; });
    if (found != recent_.end()) {
      recent_.splice(recent_.begin(), recent_, found);
      return recent_.front().second;
    }
  }
  DMASK_ASSIGN_OR_RETURN(std::shared_ptr<const ModelMesh> loaded, Load(model));
  std::lock_guard<std::mutex> lock(mutex_);
  recent_.emplace_front(key, loaded);
  while (recent_.size() > capacity_) recent_.pop_back();
  return loaded;
}

absl::StatusOr<const Library*> ModelMeshes::CatalogFor(const std::string& path) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto found = catalogs_.find(path);
  if (found == catalogs_.end()) {
    DMASK_ASSIGN_OR_RETURN(std::unique_ptr<Library> library, Library::Open(path, LibraryOptions()));
    found = catalogs_.emplace(path, std::move(library)).first;
  }
  return found->second.get();
}

absl::StatusOr<std::shared_ptr<const ModelMesh>> ModelMeshes::Load(const CachedModel& model) {
  if (model.source_path.empty()) {
    return absl::FailedPreconditionError(
        absl::StrCat("model '", model.id, "' names no source mesh in its cache"));
  }
  // A catalog entry is "catalog.sh3f:entry/path"; anything else is a mesh file.
  const size_t catalog_end = model.source_path.find(".sh3f:");
  std::unique_ptr<Library> single_file;
  const Library* library = nullptr;
  if (catalog_end != std::string::npos) {
    DMASK_ASSIGN_OR_RETURN(library, CatalogFor(model.source_path.substr(0, catalog_end + 5)));
  } else {
    DMASK_ASSIGN_OR_RETURN(single_file, Library::Open(model.source_path, LibraryOptions()));
    library = single_file.get();
  }
  const auto source = std::find_if(
      library->models().begin(), library->models().end(), [&](const ModelSource& candidate) {
        return catalog_end == std::string::npos || candidate.id == model.id;
      });
  if (source == library->models().end()) {
    return absl::NotFoundError(
        absl::StrCat("model '", model.id, "': its source ", model.source_path, " is gone"));
  }
  DMASK_ASSIGN_OR_RETURN(LoadedModel loaded, library->Load(*source));
  if (loaded.source_hash != model.source_hash) {
    return absl::FailedPreconditionError(absl::StrCat("model '", model.id, "': ", model.source_path,
                                                      " changed since its D-masks were cached"));
  }
  auto mesh = std::make_shared<ModelMesh>();
  DMASK_ASSIGN_OR_RETURN(mesh->caster, RayCaster::Create(loaded.mesh));
  mesh->mesh = std::move(loaded.mesh);
  return std::shared_ptr<const ModelMesh>(std::move(mesh));
}

}  // namespace dmask
