#pragma once

// The meshes a cache's D-masks were rendered from, found again from each
// model's source (a catalog entry or a mesh file) and checked against its
// source hash, so that what is rendered now agrees with the cached masks.
// Each comes with its ray caster. The most recently used `capacity` models are
// kept (by id and source hash, so one store serves caches swapped under it);
// catalogs are opened once. Thread safe: Get() may run concurrently
// (two first calls for one model may both load it).

#include <cstddef>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <string>

#include "absl/status/statusor.h"
#include "cache/cache.h"
#include "renderer/library.h"
#include "renderer/mesh.h"
#include "renderer/raycaster.h"

namespace dmask {

struct ModelMesh {
  TriangleMesh mesh;  // normalized, as the D-masks were rendered
  std::unique_ptr<RayCaster> caster;
};

class ModelMeshes {
 public:
  explicit ModelMeshes(size_t capacity = 16) : capacity_(capacity) {}

  // The mesh of `model` (a record of a cache). NOT_FOUND when its source is
  // gone, FAILED_PRECONDITION when the source changed since the cache was made.
  absl::StatusOr<std::shared_ptr<const ModelMesh>> Get(const CachedModel& model);

 private:
  absl::StatusOr<std::shared_ptr<const ModelMesh>> Load(const CachedModel& model);
  absl::StatusOr<const Library*> CatalogFor(const std::string& path);

  const size_t capacity_;
  std::mutex mutex_;
  std::list<std::pair<std::string, std::shared_ptr<const ModelMesh>>> recent_;  // newest first
  std::map<std::string, std::unique_ptr<Library>> catalogs_;
};

}  // namespace dmask
