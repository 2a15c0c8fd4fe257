#pragma once

// Libraries of generated meshes and their caches, built alike by the
// retrieval, pose and server tests.

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "cache/cache.h"
#include "cache/precompute.h"
#include "renderer/mesh.h"

namespace dmask::testing {

struct LibraryModel {
  std::string path;  // under the library's root: "category/name.obj"
  TriangleMesh mesh;
};

// Writes each model as an OBJ under `root`, making the folders; returns root.
std::string WriteLibrary(const std::string& root, const std::vector<LibraryModel>& models);

// table/flat.obj and table/tall.obj (boxes that look alike from few views)
// and chair/chair.obj (testing::MakeSymmetricChair).
std::vector<LibraryModel> TablesAndChair();

// Precomputes `libraries` into `cache_path` with `options` (progress off)
// and opens the cache.
absl::StatusOr<std::unique_ptr<CacheReader>> PrecomputeAndOpen(
    const std::vector<std::string>& libraries, const std::string& cache_path,
    PrecomputeOptions options = PrecomputeOptions());

}  // namespace dmask::testing
