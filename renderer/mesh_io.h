#pragma once

// Mesh import through assimp (OBJ+MTL, PLY, STL, OFF, glTF/GLB, FBX, COLLADA,
// 3DS and the rest of assimp's formats). Node transforms are applied,
// polygons triangulated, points and lines dropped, then CleanMesh() runs.
// The result is in the file's own coordinates: callers normalize.
// Thread safe: every call uses its own importer.

#include <cstdint>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "renderer/mesh.h"

namespace Assimp {
class IOSystem;
}

namespace dmask {

struct MeshImportOptions {
  // Files larger than this are refused before parsing (bounds memory).
  uint64_t max_file_bytes = uint64_t{1} << 30;
  // Meshes with more triangles are refused (bounds memory and time).
  int64_t max_triangles = 10'000'000;

  absl::Status Check() const;
};

struct ImportedMesh {
  TriangleMesh mesh;
  MeshStats stats;
};

// Imports `path` from the file system.
absl::StatusOr<ImportedMesh> ImportMeshFile(const std::string& path,
                                            const MeshImportOptions& options);

// Imports `path` through `io` (a zip archive, say), so that side files such as
// MTL resolve. Takes ownership of `io`. `display_path` names the source in
// error messages.
absl::StatusOr<ImportedMesh> ImportMeshWithIo(const std::string& path,
                                              std::unique_ptr<Assimp::IOSystem> io,
                                              const std::string& display_path,
                                              const MeshImportOptions& options);

// Imports a mesh held in memory; `extension` ("obj", "ply", ...) tells the
// format. Used by uploads and the fuzzer.
absl::StatusOr<ImportedMesh> ImportMeshFromMemory(const std::string& data,
                                                  const std::string& extension,
                                                  const MeshImportOptions& options);

// True for file names whose extension assimp imports.
bool IsMeshFileName(const std::string& name);

}  // namespace dmask
