#include "renderer/mesh_io.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <functional>
#include <new>

#include <assimp/IOStream.hpp>
#include <assimp/IOSystem.hpp>
#include <assimp/Importer.hpp>
#include <assimp/MemoryIOWrapper.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include "absl/strings/str_cat.h"
#include "renderer/zip_archive.h"
#include "util/status.h"

namespace dmask {
namespace {

// Triangulate splits polygons; nothing else, since vertex joining and
// normal generation cost time the silhouettes do not need.
constexpr unsigned kImportFlags = aiProcess_Triangulate;

// Serves files from a map (zip entries), resolving names like the zip does.
class FileMapIoSystem : public Assimp::IOSystem {
 public:
  explicit FileMapIoSystem(const std::map<std::string, std::string>* files) : files_(files) {}
  bool Exists(const char* file) const override {
    return files_->count(NormalizeZipPath(file)) > 0;
  }
  char getOsSeparator() const override { return '/'; }
  Assimp::IOStream* Open(const char* file, const char* mode) override {
    if (std::strchr(mode, 'w') != nullptr) return nullptr;
    auto it = files_->find(NormalizeZipPath(file));
    if (it == files_->end()) return nullptr;
    return new Assimp::MemoryIOStream(reinterpret_cast<const uint8_t*>(it->second.data()),
                                      it->second.size(), /*own=*/false);
  }
  void Close(Assimp::IOStream* stream) override { delete stream; }

 private:
  const std::map<std::string, std::string>* files_;
};

absl::Status AppendNode(const aiScene& scene, const aiNode& node, const aiMatrix4x4& parent,
                        int depth, const MeshImportOptions& options,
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
    if (out->mesh.vertices.size() + mesh.mNumVertices > uint64_t{0xFFFFFFF0}) {
      return absl::ResourceExhaustedError(absl::StrCat("'", display_path, "': too many vertices"));
    }
    const auto base = static_cast<uint32_t>(out->mesh.vertices.size());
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
      return absl::ResourceExhaustedError(absl::StrCat("'", display_path, "' has more than ",
                                                       options.max_triangles,
                                                       " triangles (the import limit)"));
    }
  }
  for (unsigned c = 0; c < node.mNumChildren; ++c) {
    if (node.mChildren[c] == nullptr) continue;
    DMASK_RETURN_IF_ERROR(AppendNode(scene, *node.mChildren[c], transform, depth + 1, options,
                                     display_path, out));
  }
  return absl::OkStatus();
}

absl::StatusOr<ImportedMesh> ConvertScene(const aiScene* scene, const Assimp::Importer& importer,
                                          const std::string& display_path,
                                          const MeshImportOptions& options) {
  if (scene == nullptr) {
    std::string reason = importer.GetErrorString();
    if (reason.empty()) reason = "unknown assimp error";
    return absl::InvalidArgumentError(
        absl::StrCat("cannot import '", display_path, "': ", reason));
  }
  ImportedMesh out;
  if (scene->mRootNode != nullptr) {
    DMASK_RETURN_IF_ERROR(
        AppendNode(*scene, *scene->mRootNode, aiMatrix4x4(), 0, options, display_path, &out));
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

// ---- Running an import in a child process ------------------------------------

template <typename T>
void Put(const T& value, std::string* out) {
  out->append(reinterpret_cast<const char*>(&value), sizeof(value));
}

std::string Serialize(const absl::StatusOr<ImportedMesh>& result) {
  std::string out;
  Put(static_cast<int32_t>(result.status().code()), &out);
  const std::string message(result.status().message());
  Put(static_cast<uint64_t>(message.size()), &out);
  out += message;
  if (!result.ok()) return out;
  Put(result->stats, &out);
  Put(static_cast<uint64_t>(result->mesh.vertices.size()), &out);
  out.append(reinterpret_cast<const char*>(result->mesh.vertices.data()),
             result->mesh.vertices.size() * sizeof(Eigen::Vector3f));
  Put(static_cast<uint64_t>(result->mesh.triangles.size()), &out);
  out.append(reinterpret_cast<const char*>(result->mesh.triangles.data()),
             result->mesh.triangles.size() * sizeof(std::array<uint32_t, 3>));
  return out;
}

absl::StatusOr<ImportedMesh> Deserialize(const std::string& data, const std::string& display) {
  size_t offset = 0;
  bool ok = true;
  auto take = [&](void* value, size_t size) {
    if (!ok || data.size() - offset < size) {
      ok = false;
      return;
    }
    std::memcpy(value, data.data() + offset, size);
    offset += size;
  };
  int32_t code = 0;
  uint64_t message_size = 0;
  take(&code, sizeof(code));
  take(&message_size, sizeof(message_size));
  if (!ok || data.size() - offset < message_size) {
    return absl::InternalError(absl::StrCat("import of '", display, "' returned garbled data"));
  }
  const std::string message = data.substr(offset, message_size);
  offset += message_size;
  if (code != 0) return absl::Status(static_cast<absl::StatusCode>(code), message);
  ImportedMesh mesh;
  take(&mesh.stats, sizeof(mesh.stats));
  uint64_t vertices = 0, triangles = 0;
  take(&vertices, sizeof(vertices));
  if (ok && vertices <= (data.size() - offset) / sizeof(Eigen::Vector3f)) {
    mesh.mesh.vertices.resize(vertices);
    take(mesh.mesh.vertices.data(), vertices * sizeof(Eigen::Vector3f));
  } else {
    ok = false;
  }
  take(&triangles, sizeof(triangles));
  if (ok && triangles <= (data.size() - offset) / sizeof(std::array<uint32_t, 3>)) {
    mesh.mesh.triangles.resize(triangles);
    take(mesh.mesh.triangles.data(), triangles * sizeof(std::array<uint32_t, 3>));
  } else {
    ok = false;
  }
  if (!ok || offset != data.size()) {
    return absl::InternalError(absl::StrCat("import of '", display, "' returned garbled data"));
  }
  return mesh;
}

uint64_t CurrentAddressSpace() {
  std::FILE* statm = std::fopen("/proc/self/statm", "r");
  unsigned long long pages = 0;
  if (statm != nullptr) {
    if (std::fscanf(statm, "%llu", &pages) != 1) pages = 0;
    std::fclose(statm);
  }
  return pages * static_cast<uint64_t>(::sysconf(_SC_PAGESIZE));
}

bool WriteAll(int fd, const std::string& data) {
  size_t done = 0;
  while (done < data.size()) {
    const ssize_t put = ::write(fd, data.data() + done, data.size() - done);
    if (put < 0 && errno == EINTR) continue;
    if (put <= 0) return false;
    done += static_cast<size_t>(put);
  }
  return true;
}

absl::StatusOr<ImportedMesh> RunIsolated(
    const std::function<absl::StatusOr<ImportedMesh>()>& import, const std::string& display,
    const MeshImportOptions& options) {
  if (!options.isolate) return import();
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) {
    return absl::InternalError(absl::StrCat("cannot create a pipe: ", std::strerror(errno)));
  }
  const uint64_t address_limit = CurrentAddressSpace() + options.memory_limit_bytes;
  const pid_t child = ::fork();
  if (child < 0) {
    ::close(fds[0]);
    ::close(fds[1]);
    return absl::ResourceExhaustedError(absl::StrCat("cannot fork: ", std::strerror(errno)));
  }
  if (child == 0) {
    ::close(fds[0]);
    const rlimit memory{address_limit, address_limit};
    ::setrlimit(RLIMIT_AS, &memory);
    ::alarm(static_cast<unsigned>(std::max(1.0, options.timeout_seconds)));
    std::string reply;
    try {
      reply = Serialize(import());
    } catch (const std::bad_alloc&) {
      reply = Serialize(absl::ResourceExhaustedError(absl::StrCat(
          "importing '", display, "' needs more than the memory limit of ",
          options.memory_limit_bytes >> 20, " MiB")));
    } catch (const std::exception& error) {
      reply = Serialize(absl::InvalidArgumentError(
          absl::StrCat("cannot import '", display, "': ", error.what())));
    }
    _exit(WriteAll(fds[1], reply) ? 0 : 1);
  }
  ::close(fds[1]);
  std::string reply;
  char buffer[1 << 16];
  while (true) {
    const ssize_t got = ::read(fds[0], buffer, sizeof(buffer));
    if (got < 0 && errno == EINTR) continue;
    if (got <= 0) break;
    reply.append(buffer, static_cast<size_t>(got));
  }
  ::close(fds[0]);
  int status = 0;
  while (::waitpid(child, &status, 0) < 0 && errno == EINTR) {
  }
  if (WIFSIGNALED(status)) {
    const int signal = WTERMSIG(status);
    if (signal == SIGALRM) {
      return absl::DeadlineExceededError(absl::StrCat("importing '", display, "' took over ",
                                                      options.timeout_seconds,
                                                      " s (the importer hung on it)"));
    }
    return absl::InvalidArgumentError(absl::StrCat("the importer crashed (signal ", signal, ", ",
                                                   strsignal(signal), ") on '", display, "'"));
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    return absl::InternalError(absl::StrCat("the import of '", display, "' failed"));
  }
  return Deserialize(reply, display);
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
  if (max_file_bytes == 0) return absl::InvalidArgumentError("max_file_bytes must be positive");
  if (max_triangles <= 0) return absl::InvalidArgumentError("max_triangles must be positive");
  if (!(timeout_seconds >= 1)) {
    return absl::InvalidArgumentError("import timeout must be at least 1 s");
  }
  if (memory_limit_bytes < (uint64_t{64} << 20)) {
    return absl::InvalidArgumentError("import memory limit must be at least 64 MiB");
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
    return absl::InvalidArgumentError(absl::StrCat("mesh path '", path, "' is not a regular file"));
  }
  if (info.st_size == 0) {
    return absl::InvalidArgumentError(absl::StrCat("mesh file '", path, "' is empty"));
  }
  if (static_cast<uint64_t>(info.st_size) > options.max_file_bytes) {
    return absl::ResourceExhaustedError(absl::StrCat("mesh file '", path, "' has ", info.st_size,
                                                     " bytes, over the limit of ",
                                                     options.max_file_bytes));
  }
  if (::access(path.c_str(), R_OK) != 0) {
    return absl::PermissionDeniedError(absl::StrCat("mesh file '", path, "' is not readable"));
  }
  return RunIsolated(
      [&]() -> absl::StatusOr<ImportedMesh> {
        Assimp::Importer importer;
        return ConvertScene(importer.ReadFile(path, kImportFlags), importer, path, options);
      },
      path, options);
}

absl::StatusOr<ImportedMesh> ImportMeshFromFiles(const std::map<std::string, std::string>& files,
                                                 const std::string& main,
                                                 const std::string& display_path,
                                                 const MeshImportOptions& options) {
  auto it = files.find(NormalizeZipPath(main));
  if (it == files.end()) {
    return absl::NotFoundError(absl::StrCat("'", display_path, "' does not exist"));
  }
  if (it->second.empty()) {
    return absl::InvalidArgumentError(absl::StrCat("'", display_path, "' is empty"));
  }
  return RunIsolated(
      [&]() -> absl::StatusOr<ImportedMesh> {
        Assimp::Importer importer;
        importer.SetIOHandler(new FileMapIoSystem(&files));  // The importer owns it.
        return ConvertScene(importer.ReadFile(NormalizeZipPath(main), kImportFlags), importer,
                            display_path, options);
      },
      display_path, options);
}

absl::StatusOr<ImportedMesh> ImportMeshFromMemory(const std::string& data,
                                                  const std::string& extension,
                                                  const MeshImportOptions& options) {
  const std::string name = absl::StrCat("<memory>.", extension);
  if (data.empty()) return absl::InvalidArgumentError("mesh data is empty");
  if (data.size() > options.max_file_bytes) {
    return absl::ResourceExhaustedError(absl::StrCat(
        "mesh data has ", data.size(), " bytes, over the limit of ", options.max_file_bytes));
  }
  return RunIsolated(
      [&]() -> absl::StatusOr<ImportedMesh> {
        Assimp::Importer importer;
        const aiScene* scene = importer.ReadFileFromMemory(data.data(), data.size(), kImportFlags,
                                                           extension.c_str());
        return ConvertScene(scene, importer, name, options);
      },
      name, options);
}

bool IsMeshFileName(const std::string& name) {
  const std::string extension = LowerExtension(name);
  if (extension.empty()) return false;
  static const char* const kSkipped[] = {"mtl", "png", "jpg", "jpeg", "txt", "bin", "json", "md"};
  for (const char* skipped : kSkipped) {
    if (extension == skipped) return false;
  }
  Assimp::Importer importer;
  return importer.IsExtensionSupported(absl::StrCat(".", extension));
}

}  // namespace dmask
