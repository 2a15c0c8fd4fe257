#include "tests/support/test_library.h"

#include <filesystem>

#include "tests/support/test_support.h"
#include "util/status.h"

namespace dmask::testing {

std::string WriteLibrary(const std::string& root, const std::vector<LibraryModel>& models) {
  for (const LibraryModel& model : models) {
    const std::filesystem::path path = std::filesystem::path(root) / model.path;
    std::filesystem::create_directories(path.parent_path());
    WriteObj(model.mesh, path.string());
  }
  return root;
}

std::vector<LibraryModel> TablesAndChair() {
  return {{"table/flat.obj", MakeBox({1.0f, 0.1f, 0.6f})},
          {"table/tall.obj", MakeBox({0.3f, 1.0f, 0.3f})},
          {"chair/chair.obj", MakeSymmetricChair()}};
}

absl::StatusOr<std::unique_ptr<CacheReader>> PrecomputeAndOpen(
    const std::vector<std::string>& libraries, const std::string& cache_path,
    PrecomputeOptions options) {
  options.progress = false;
  DMASK_RETURN_IF_ERROR(Precompute(libraries, cache_path, options).status());
  return CacheReader::Open(cache_path);
}

}  // namespace dmask::testing
