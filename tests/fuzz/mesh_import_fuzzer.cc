// libFuzzer target: mesh import from memory, in process (so crashes show).
// The first byte picks the format.

#include <cstddef>
#include <cstdint>
#include <string>

#include "renderer/mesh.h"
#include "renderer/mesh_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const char* const kFormats[] = {"obj", "ply", "stl", "off", "gltf",
                                         "glb", "fbx", "dae", "3ds"};
  if (size < 2) return 0;
  const char* format = kFormats[data[0] % (sizeof(kFormats) / sizeof(kFormats[0]))];
  dmask::MeshImportOptions options;
  options.isolate = false;
  options.max_triangles = 1'000'000;
  auto imported = dmask::ImportMeshFromMemory(
      std::string(reinterpret_cast<const char*>(data) + 1, size - 1), format, options);
  if (imported.ok()) {
    dmask::ApplyNormalization(dmask::ComputeNormalization(imported->mesh), &imported->mesh);
  }
  return 0;
}
