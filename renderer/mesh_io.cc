#include "renderer/mesh_io.h"

#include <sys/stat.h>

#include <algorithm>
#include <cctype>

#include <assimp/Importer.hpp>
#include <assimp/IOSystem.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include "absl/strings/str_cat.h"
#include "util/status.h"

namespace dmask {
namespace {

// Triangulate splits polygons; nothing else, since vertex joining and
// normal generation cost time the silhouettes do not need.
constexpr unsigned kImportFlags = aiProcess_Triangulate;

absl::Status AppendNode(const aiScene& scene, const aiNode& node,
                        const aiMatrix4x4& parent, int depth,
                        const MeshImportOptions& options,
                        const std::string& display_path, ImportedMesh* out) {
  if (depth > 256) {
    return absl::InvalidArgumentError(
        absl::StrCat("'", display_path, "': node hierarchy deeper than 256"));
  }
  const aiMatrix4x4 transform = parent * node.mTransformation;
  for (unsigned m = 0; m < node.mNumMeshes; ++m) {
    if (node.mMeshes[m] >= scene.mNumMeshes) continue;
    const aiMesh& mesh = *scene.mMeshes[node.mMeshes[m]];
    if (mesh.mVertices == nullptr) continue;
    const auto base = static_cast<uint32_t>(out->mesh.vertices.size());
    if (out->mesh.vertices.size() + mesh.mNumVertices > uint64_t{0xFFFFFFF0}) {
      return absl::ResourceExhaustedError(
          absl::StrCat("'", display_path, "': too many vertices"));
    }
    for (unsigned v = 0; v < mesh.mNumVertices; ++v) {
      const aiVector3D p = transform * mesh.mVertices[v];
      out->mesh.vertices.emplace_back(p.x, p.y, p.z);
    }
    for (unsigned f = 0; f < mesh.mNumFaces; ++f) {
      const aiFace& face = mesh.mFaces[f];
      ++out->stats.input_faces;
      if (face.mNumIndices != 3) {
        ++out->stats.dropped_points_lines;
        continue;
      }
      std::array<uint32_t, 3> triangle{};
      bool valid = true;
      for (int k = 0; k < 3; ++k) {
        if (face.mIndices[k] >= mesh.mNumVertices) valid = false;
        triangle[k] = base + face.mIndices[k];
      }
      if (!valid) {
        ++out->stats.dropped_degenerate;
        continue;
      }
      out->mesh.triangles.push_back(triangle);
    }
    if (static_cast<int64_t>(out->mesh.triangles.size()) > options.max_triangles) {
      return absl::ResourceExhaustedError(absl::StrCat(
          "'", display_path, "' has more than ", options.max_triangles,
          " triangles (the import limit)"));
    }
  }
  for (unsigned c = 0; c < node.mNumChildren; ++c) {
    if (node.mChildren[c] == nullptr) continue;
    DMASK_RETURN_IF_ERROR(AppendNode(scene, *node.mChildren[c], transform,
                                     depth + 1, options, display_path, out));
  }
  return absl::OkStatus();
}

absl::StatusOr<ImportedMesh> ConvertScene(const aiScene* scene,
                                          const Assimp::Importer& importer,
                                          const std::string& display_path,
                                          const MeshImportOptions& options) {
  if (scene == nullptr) {
    std::string reason = importer.GetErrorString();
    if (reason.empty()) reason = "unknown assimp error";
    return absl::InvalidArgumentError(
        absl::StrCat("cannot import '", display_path, "': ", reason));
  }
  int64_t face_total = 0;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    face_total += scene->mMeshes[m]->mNumFaces;
  }
  ImportedMesh out;
  if (scene->mRootNode != nullptr) {
    DMASK_RETURN_IF_ERROR(AppendNode(*scene, *scene->mRootNode, aiMatrix4x4(), 0,
                                     options, display_path, &out));
  }
  CleanMesh(&out.mesh, &out.stats);
  if (out.mesh.triangles.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "'", display_path, "' has no usable triangles (", out.stats.input_faces,
        " faces: ", out.stats.dropped_points_lines, " points/lines, ",
        out.stats.dropped_degenerate, " degenerate, ", out.stats.dropped_nonfinite,
        " non-finite)"));
  }
  return out;
}

std::string LowerExtension(const std::string& name) {
  const size_t dot = name.rfind('.');
  if (dot == std::string::npos) return "";
  std::string extension = name.substr(dot + 1);
  std::transform(extension.begin(), extension.end(), extension.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  return extension;
}

}  // namespace

absl::Status MeshImportOptions::Check() const {
  if (max_file_bytes == 0) {
    return absl::InvalidArgumentError("max_file_bytes must be positive");
  }
  if (max_triangles <= 0) {
    return absl::InvalidArgumentError("max_triangles must be positive");
  }
  return absl::OkStatus();
}

absl::StatusOr<ImportedMesh> ImportMeshFile(const std::string& path,
                                            const MeshImportOptions& options) {
  struct stat info {};
  if (::stat(path.c_str(), &info) != 0) {
    return absl::NotFoundError(absl::StrCat("mesh file '", path, "' does not exist"));
  }
  if (!S_ISREG(info.st_mode)) {
    return absl::InvalidArgumentError(
        absl::StrCat("mesh path '", path, "' is not a regular file"));
  }
  if (info.st_size == 0) {
    return absl::InvalidArgumentError(absl::StrCat("mesh file '", path, "' is empty"));
  }
  if (static_cast<uint64_t>(info.st_size) > options.max_file_bytes) {
    return absl::ResourceExhaustedError(absl::StrCat(
        "mesh file '", path, "' has ", info.st_size, " bytes, over the limit of ",
        options.max_file_bytes));
  }
  Assimp::Importer importer;
  const aiScene* scene = importer.ReadFile(path, kImportFlags);
  return ConvertScene(scene, importer, path, options);
}

absl::StatusOr<ImportedMesh> ImportMeshWithIo(const std::string& path,
                                              std::unique_ptr<Assimp::IOSystem> io,
                                              const std::string& display_path,
                                              const MeshImportOptions& options) {
  Assimp::Importer importer;
  importer.SetIOHandler(io.release());  // The importer owns and deletes it.
  const aiScene* scene = importer.ReadFile(path, kImportFlags);
  return ConvertScene(scene, importer, display_path, options);
}

absl::StatusOr<ImportedMesh> ImportMeshFromMemory(const std::string& data,
                                                  const std::string& extension,
                                                  const MeshImportOptions& options) {
  const std::string name = absl::StrCat("<memory>.", extension);
  if (data.empty()) {
    return absl::InvalidArgumentError("mesh data is empty");
  }
  if (data.size() > options.max_file_bytes) {
    return absl::ResourceExhaustedError(absl::StrCat(
        "mesh data has ", data.size(), " bytes, over the limit of ",
        options.max_file_bytes));
  }
  Assimp::Importer importer;
  const aiScene* scene =
      importer.ReadFileFromMemory(data.data(), data.size(), kImportFlags,
                                  extension.c_str());
  return ConvertScene(scene, importer, name, options);
}

bool IsMeshFileName(const std::string& name) {
  const std::string extension = LowerExtension(name);
  if (extension.empty()) return false;
  static const char* const kSkipped[] = {"mtl", "png", "jpg", "jpeg", "txt", "bin"};
  for (const char* skipped : kSkipped) {
    if (extension == skipped) return false;
  }
  Assimp::Importer importer;
  return importer.IsExtensionSupported(absl::StrCat(".", extension));
}

}  // namespace dmask
