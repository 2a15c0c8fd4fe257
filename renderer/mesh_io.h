#pragma once

// Mesh import through assimp (OBJ+MTL, PLY, STL, OFF, glTF/GLB, FBX, COLLADA,
// 3DS and the rest of assimp's formats). Node transforms are applied,
// polygons triangulated, points and lines dropped, then CleanMesh() runs.
// The result is in the file's own coordinates: callers normalize.
//
// assimp hangs or crashes on some malformed files, so by default imports run
// in worker processes (forked once, reused) with a time and memory limit: a
// bad file costs an error naming it, never the caller. Thread safe.
//
// What an error says of the file: DEADLINE_EXCEEDED, the importer hung past
// the timeout; UNAVAILABLE, the importer was lost for reasons of the machine,
// not of the file (killed by SIGKILL from outside, as an out-of-memory killer
// or a scheduler's limit does; exited; could not be started): worth retrying
// (IsImporterLoss); any other code, the file's doing, the same every time.

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "renderer/mesh.h"

namespace dmask {

struct MeshImportOptions {
  // Files larger than this are refused before parsing.
  uint64_t max_file_bytes = uint64_t{1} << 30;
  // Meshes with more triangles are refused.
  int64_t max_triangles = 10'000'000;
  // Run assimp in a child process (see above). Off only for fuzzing.
  bool isolate = true;
  // Also import texture coordinates, materials and the texture images they
  // name (for shaded rendering); silhouettes need none of it.
  bool appearance = false;
  // Limits of the child: wall time, and address space beyond the parent's.
  double timeout_seconds = 120;
  uint64_t memory_limit_bytes = uint64_t{8} << 30;

  absl::Status Check() const;
};

struct ImportedMesh {
  TriangleMesh mesh;
  MeshStats stats;
  std::vector<SurfaceMaterial> materials;  // with `appearance`; indexed by triangle_materials
};

// Imports `path` from the file system.
absl::StatusOr<ImportedMesh> ImportMeshFile(const std::string& path,
                                            const MeshImportOptions& options);

// Imports `main` out of in-memory files (a zip archive's entries, say): keys
// are paths, so side files such as MTL resolve relative to `main`.
// `display_path` names the source in error messages.
absl::StatusOr<ImportedMesh> ImportMeshFromFiles(const std::map<std::string, std::string>& files,
                                                 const std::string& main,
                                                 const std::string& display_path,
                                                 const MeshImportOptions& options);

// Imports one mesh held in memory; `extension` ("obj", "ply", ...) names the
// format. Used by uploads and the fuzzer.
absl::StatusOr<ImportedMesh> ImportMeshFromMemory(const std::string& data,
                                                  const std::string& extension,
                                                  const MeshImportOptions& options);

// Whether an import failed for reasons of the machine, not of the file (see
// above): the same import may succeed when tried again.
bool IsImporterLoss(const absl::Status& status);

namespace internal {
// Called in the importer process before each import, with the file's
// display path: tests inject the machine's faults through it (a SIGKILL, as
// an out-of-memory killer would send). Null: none. Workers keep the value
// they were forked with, so set it before the first import of the process.
extern void (*importer_fault_for_testing)(const std::string& display);
}  // namespace internal

// Peak resident memory of the importer processes now idle, summed.
int64_t ImporterPeakRssBytes();

// True for file names whose extension assimp imports.
bool IsMeshFileName(const std::string& name);
// True for the files a mesh file refers to and the importer reads with it:
// material libraries (.mtl) and texture images.
bool IsMeshCompanionFileName(const std::string& name);

// Writes `mesh` as an OBJ (vertices and faces only), atomically: the form in
// which dmask's datasets hold their normalized models.
absl::Status WriteObjFile(const TriangleMesh& mesh, const std::string& path);

}  // namespace dmask
