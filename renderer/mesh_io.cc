#include "renderer/mesh_io.h"

#include <assimp/MemoryIOWrapper.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <assimp/IOStream.hpp>
#include <assimp/IOSystem.hpp>
#include <assimp/Importer.hpp>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <mutex>
#include <new>
#include <optional>
#include <set>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "renderer/zip_archive.h"
#include "util/file.h"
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
  bool Exists(const char* file) const override { return files_->count(NormalizeZipPath(file)) > 0; }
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
      if (options.appearance) {
        const aiVector3D* uv = mesh.mTextureCoords[0];
        out->mesh.texcoords.emplace_back(uv != nullptr ? uv[v].x : 0.0f,
                                         uv != nullptr ? uv[v].y : 0.0f);
      }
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
      if (options.appearance) {
        out->mesh.triangle_materials.push_back(
            static_cast<uint16_t>(std::min<unsigned>(mesh.mMaterialIndex, 0xFFFF)));
      }
    }
    if (static_cast<int64_t>(out->mesh.triangles.size()) > options.max_triangles) {
      return absl::ResourceExhaustedError(absl::StrCat("'", display_path, "' has more than ",
                                                       options.max_triangles,
                                                       " triangles (the import limit)"));
    }
  }
  for (unsigned c = 0; c < node.mNumChildren; ++c) {
    if (node.mChildren[c] == nullptr) continue;
    DMASK_RETURN_IF_ERROR(
        AppendNode(scene, *node.mChildren[c], transform, depth + 1, options, display_path, out));
  }
  return absl::OkStatus();
}

// Finds a texture file's bytes: an embedded texture ("*N"), or a file beside
// the model (`lookup` reads one by path; names are tried as written, then by
// their last component, since exporters write absolute Windows paths).
std::string TextureBytes(const aiScene& scene, const std::string& name,
                         const std::function<std::string(const std::string&)>& lookup) {
  constexpr uint32_t kMaxTextureBytes = 32u << 20;
  if (!name.empty() && name[0] == '*') {
    const unsigned index = static_cast<unsigned>(std::atoi(name.c_str() + 1));
    if (index >= scene.mNumTextures || scene.mTextures[index] == nullptr) return "";
    const aiTexture& texture = *scene.mTextures[index];
    // Compressed (PNG, JPEG) embedded textures have height 0 and width bytes.
    if (texture.mHeight != 0 || texture.mWidth > kMaxTextureBytes) return "";
    return std::string(reinterpret_cast<const char*>(texture.pcData), texture.mWidth);
  }
  std::string path = name;
  std::replace(path.begin(), path.end(), '\\', '/');
  std::string bytes = lookup(path);
  if (bytes.empty() && path.find('/') != std::string::npos) {
    bytes = lookup(path.substr(path.rfind('/') + 1));
  }
  return bytes.size() <= kMaxTextureBytes ? bytes : "";
}

std::vector<SurfaceMaterial> ConvertMaterials(
    const aiScene& scene, const std::function<std::string(const std::string&)>& lookup) {
  std::vector<SurfaceMaterial> materials;
  for (unsigned m = 0; m < scene.mNumMaterials; ++m) {
    SurfaceMaterial material;
    const aiMaterial* source = scene.mMaterials[m];
    if (source == nullptr) {
      materials.push_back(material);
      continue;
    }
    aiColor3D diffuse;
    if (source->Get(AI_MATKEY_COLOR_DIFFUSE, diffuse) == AI_SUCCESS && std::isfinite(diffuse.r) &&
        std::isfinite(diffuse.g) && std::isfinite(diffuse.b)) {
      material.diffuse = Eigen::Vector3f(diffuse.r, diffuse.g, diffuse.b).cwiseMax(0).cwiseMin(1);
    }
    float opacity = 1.0f;
    if (source->Get(AI_MATKEY_OPACITY, opacity) == AI_SUCCESS && std::isfinite(opacity)) {
      material.opacity = std::clamp(opacity, 0.0f, 1.0f);
    }
    aiString texture;
    if (source->GetTexture(aiTextureType_DIFFUSE, 0, &texture) == AI_SUCCESS &&
        texture.length > 0) {
      material.texture_name = texture.C_Str();
      material.texture_bytes = TextureBytes(scene, material.texture_name, lookup);
    }
    materials.push_back(std::move(material));
  }
  return materials;
}

absl::StatusOr<ImportedMesh> ConvertScene(const aiScene* scene, const Assimp::Importer& importer,
                                          const std::string& display_path,
                                          const MeshImportOptions& options) {
  if (scene == nullptr) {
    std::string reason = importer.GetErrorString();
    if (reason.empty()) reason = "unknown assimp error";
    return absl::InvalidArgumentError(absl::StrCat("cannot import '", display_path, "': ", reason));
  }
  ImportedMesh out;
  if (scene->mRootNode != nullptr) {
    DMASK_RETURN_IF_ERROR(
        AppendNode(*scene, *scene->mRootNode, aiMatrix4x4(), 0, options, display_path, &out));
  }
  if (options.appearance && scene->mNumMaterials > 0) {
    out.materials.resize(scene->mNumMaterials);  // ImportInProcess fills them in
  }
  for (uint16_t& material : out.mesh.triangle_materials) {
    if (material >= out.materials.size()) material = 0;
  }
  if (out.materials.empty()) out.mesh.triangle_materials.clear();
  CleanMesh(&out.mesh, &out.stats);
  if (out.mesh.triangles.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "'", display_path, "' has no usable triangles (", out.stats.input_faces,
        " faces: ", out.stats.dropped_points_lines, " points/lines, ", out.stats.dropped_degenerate,
        " degenerate, ", out.stats.dropped_nonfinite, " non-finite)"));
  }
  return out;
}

// ---- Running imports in worker processes -------------------------------------
//
// Workers are forked once and reused, so their heaps stay warm (a fresh
// process pays ~70 ms of page faults per import). A worker that hangs past
// the timeout is killed; one that crashes is reaped; either is replaced by a
// fresh fork on the next import.

template <typename T>
void Put(const T& value, std::string* out) {
  out->append(reinterpret_cast<const char*>(&value), sizeof(value));
}

void PutString(const std::string& text, std::string* out) {
  Put(static_cast<uint64_t>(text.size()), out);
  out->append(text);
}

class Reader {
 public:
  explicit Reader(const std::string& data) : data_(data) {}
  template <typename T>
  bool Get(T* value) {
    if (data_.size() - offset_ < sizeof(T)) return false;
    std::memcpy(static_cast<void*>(value), data_.data() + offset_, sizeof(T));
    offset_ += sizeof(T);
    return true;
  }
  bool GetString(std::string* text) {
    uint64_t size = 0;
    if (!Get(&size) || data_.size() - offset_ < size) return false;
    text->assign(data_, offset_, size);
    offset_ += size;
    return true;
  }
  template <typename T>
  bool GetArray(std::vector<T>* values) {
    uint64_t count = 0;
    if (!Get(&count) || count > (data_.size() - offset_) / sizeof(T)) return false;
    values->resize(count);
    std::memcpy(static_cast<void*>(values->data()), data_.data() + offset_, count * sizeof(T));
    offset_ += count * sizeof(T);
    return true;
  }
  bool AtEnd() const { return offset_ == data_.size(); }

 private:
  const std::string& data_;
  size_t offset_ = 0;
};

// What a worker is asked to import.
struct ImportRequest {
  enum Kind : uint32_t { kFile = 0, kFiles = 1, kMemory = 2 } kind = kFile;
  std::string path;     // kFile: the path; kFiles: the main entry; kMemory: the extension
  std::string display;  // for messages
  int64_t max_triangles = 0;
  uint8_t appearance = 0;
  std::map<std::string, std::string> files;  // kFiles: the entries; kMemory: {"", data}
};

std::string SerializeRequest(const ImportRequest& request) {
  std::string out;
  Put(static_cast<uint32_t>(request.kind), &out);
  PutString(request.path, &out);
  PutString(request.display, &out);
  Put(request.max_triangles, &out);
  Put(request.appearance, &out);
  Put(static_cast<uint64_t>(request.files.size()), &out);
  for (const auto& [name, contents] : request.files) {
    PutString(name, &out);
    PutString(contents, &out);
  }
  return out;
}

bool DeserializeRequest(const std::string& data, ImportRequest* request) {
  Reader reader(data);
  uint32_t kind = 0;
  uint64_t count = 0;
  if (!reader.Get(&kind) || kind > 2 || !reader.GetString(&request->path) ||
      !reader.GetString(&request->display) || !reader.Get(&request->max_triangles) ||
      !reader.Get(&request->appearance) || !reader.Get(&count)) {
    return false;
  }
  request->kind = static_cast<ImportRequest::Kind>(kind);
  for (uint64_t i = 0; i < count; ++i) {
    std::string name, contents;
    if (!reader.GetString(&name) || !reader.GetString(&contents)) return false;
    request->files[name] = std::move(contents);
  }
  return reader.AtEnd();
}

std::string SerializeResult(const absl::StatusOr<ImportedMesh>& result) {
  std::string out;
  Put(static_cast<int32_t>(result.status().code()), &out);
  PutString(std::string(result.status().message()), &out);
  if (!result.ok()) return out;
  Put(result->stats, &out);
  Put(static_cast<uint64_t>(result->mesh.vertices.size()), &out);
  out.append(reinterpret_cast<const char*>(result->mesh.vertices.data()),
             result->mesh.vertices.size() * sizeof(Eigen::Vector3f));
  Put(static_cast<uint64_t>(result->mesh.triangles.size()), &out);
  out.append(reinterpret_cast<const char*>(result->mesh.triangles.data()),
             result->mesh.triangles.size() * sizeof(std::array<uint32_t, 3>));
  Put(static_cast<uint64_t>(result->mesh.texcoords.size()), &out);
  out.append(reinterpret_cast<const char*>(result->mesh.texcoords.data()),
             result->mesh.texcoords.size() * sizeof(Eigen::Vector2f));
  Put(static_cast<uint64_t>(result->mesh.triangle_materials.size()), &out);
  out.append(reinterpret_cast<const char*>(result->mesh.triangle_materials.data()),
             result->mesh.triangle_materials.size() * sizeof(uint16_t));
  Put(static_cast<uint64_t>(result->materials.size()), &out);
  for (const SurfaceMaterial& material : result->materials) {
    Put(material.diffuse, &out);
    Put(material.opacity, &out);
    PutString(material.texture_name, &out);
    PutString(material.texture_bytes, &out);
  }
  return out;
}

absl::StatusOr<ImportedMesh> DeserializeResult(const std::string& data,
                                               const std::string& display) {
  Reader reader(data);
  int32_t code = 0;
  std::string message;
  const absl::Status garbled =
      absl::InternalError(absl::StrCat("the importer returned garbled data for '", display, "'"));
  if (!reader.Get(&code) || !reader.GetString(&message)) return garbled;
  if (code != 0) return absl::Status(static_cast<absl::StatusCode>(code), message);
  ImportedMesh mesh;
  uint64_t materials = 0;
  if (!reader.Get(&mesh.stats) || !reader.GetArray(&mesh.mesh.vertices) ||
      !reader.GetArray(&mesh.mesh.triangles) || !reader.GetArray(&mesh.mesh.texcoords) ||
      !reader.GetArray(&mesh.mesh.triangle_materials) || !reader.Get(&materials) ||
      materials > 0xFFFF) {
    return garbled;
  }
  mesh.materials.resize(materials);
  for (SurfaceMaterial& material : mesh.materials) {
    if (!reader.Get(&material.diffuse) || !reader.Get(&material.opacity) ||
        !reader.GetString(&material.texture_name) || !reader.GetString(&material.texture_bytes)) {
      return garbled;
    }
  }
  if (!reader.AtEnd()) return garbled;
  return mesh;
}

absl::StatusOr<ImportedMesh> ImportInProcess(const ImportRequest& request) {
  MeshImportOptions options;
  options.max_triangles = request.max_triangles;
  options.appearance = request.appearance != 0;
  Assimp::Importer importer;
  const aiScene* scene = nullptr;
  switch (request.kind) {
    case ImportRequest::kFile:
      scene = importer.ReadFile(request.path, kImportFlags);
      break;
    case ImportRequest::kFiles:
      importer.SetIOHandler(new FileMapIoSystem(&request.files));  // The importer owns it.
      scene = importer.ReadFile(NormalizeZipPath(request.path), kImportFlags);
      break;
    case ImportRequest::kMemory: {
      const std::string& data = request.files.at("");
      scene =
          importer.ReadFileFromMemory(data.data(), data.size(), kImportFlags, request.path.c_str());
      break;
    }
  }
  absl::StatusOr<ImportedMesh> mesh = ConvertScene(scene, importer, request.display, options);
  if (!mesh.ok() || mesh->materials.empty()) return mesh;
  // Side files resolve against the main file's folder, as the importer's do.
  const std::string& main = request.kind == ImportRequest::kMemory ? std::string() : request.path;
  const std::string folder =
      main.find('/') == std::string::npos ? std::string() : main.substr(0, main.rfind('/') + 1);
  const auto lookup = [&](const std::string& name) -> std::string {
    if (request.kind == ImportRequest::kFiles) {
      auto it = request.files.find(NormalizeZipPath(folder + name));
      return it == request.files.end() ? std::string() : it->second;
    }
    if (request.kind == ImportRequest::kFile) {
      absl::StatusOr<std::string> bytes = ReadFile(folder + name, 32u << 20);
      return bytes.ok() ? *std::move(bytes) : std::string();
    }
    return std::string();
  };
  mesh->materials = ConvertMaterials(*scene, lookup);
  return mesh;
}

bool WriteAll(int fd, const std::string& data) {
  size_t done = 0;
  while (done < data.size()) {
    const ssize_t put = ::send(fd, data.data() + done, data.size() - done, MSG_NOSIGNAL);
    if (put < 0 && errno == EINTR) continue;
    if (put <= 0) return false;
    done += static_cast<size_t>(put);
  }
  return true;
}

bool WriteMessage(int fd, const std::string& payload) {
  std::string framed;
  Put(static_cast<uint64_t>(payload.size()), &framed);
  return WriteAll(fd, framed) && WriteAll(fd, payload);
}

// Reads exactly `size` bytes before `deadline` (none: wait forever).
enum class ReadResult { kOk, kClosed, kTimeout };
ReadResult ReadExactly(int fd, size_t size, std::string* out,
                       std::optional<std::chrono::steady_clock::time_point> deadline) {
  out->resize(size);
  size_t done = 0;
  while (done < size) {
    if (deadline) {
      const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
          *deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0) return ReadResult::kTimeout;
      pollfd poll_fd{fd, POLLIN, 0};
      const int ready =
          ::poll(&poll_fd, 1, static_cast<int>(std::min<int64_t>(left.count(), 1 << 30)));
      if (ready < 0 && errno == EINTR) continue;
      if (ready == 0) return ReadResult::kTimeout;
    }
    const ssize_t got = ::read(fd, out->data() + done, size - done);
    if (got < 0 && errno == EINTR) continue;
    if (got <= 0) return ReadResult::kClosed;
    done += static_cast<size_t>(got);
  }
  return ReadResult::kOk;
}

ReadResult ReadMessage(int fd, std::string* payload,
                       std::optional<std::chrono::steady_clock::time_point> deadline) {
  std::string header;
  const ReadResult result = ReadExactly(fd, sizeof(uint64_t), &header, deadline);
  if (result != ReadResult::kOk) return result;
  uint64_t size = 0;
  std::memcpy(&size, header.data(), sizeof(size));
  if (size > (uint64_t{1} << 36)) return ReadResult::kClosed;
  return ReadExactly(fd, size, payload, deadline);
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

// The worker keeps only its own socket, so that it sees end-of-file, and
// exits, once the parent is gone. (PR_SET_PDEATHSIG would not do: it fires
// when the forking thread ends, not the process.)
[[noreturn]] void WorkerLoop(int socket, uint64_t address_limit) {
  const int fd = 3;
  if (socket != fd && (::dup2(socket, fd) < 0 || ::close(socket) != 0)) _exit(1);
  ::close_range(fd + 1, ~0U, 0);
  const rlimit memory{address_limit, address_limit};
  ::setrlimit(RLIMIT_AS, &memory);
  while (true) {
    std::string message;
    if (ReadMessage(fd, &message, std::nullopt) != ReadResult::kOk) _exit(0);
    ImportRequest request;
    std::string reply;
    bool exit_after = false;
    if (!DeserializeRequest(message, &request)) {
      reply = SerializeResult(absl::InternalError("the importer got a garbled request"));
    } else {
      if (internal::importer_fault_for_testing != nullptr) {
        internal::importer_fault_for_testing(request.display);
      }
      try {
        reply = SerializeResult(ImportInProcess(request));
      } catch (const std::bad_alloc&) {
        reply = SerializeResult(absl::ResourceExhaustedError(
            absl::StrCat("importing '", request.display, "' needs more than the memory limit")));
        exit_after = true;  // The heap may be in a poor state; start afresh.
      } catch (const std::exception& error) {
        reply = SerializeResult(absl::InvalidArgumentError(
            absl::StrCat("cannot import '", request.display, "': ", error.what())));
      }
    }
    if (!WriteMessage(fd, reply) || exit_after) _exit(0);
  }
}

class WorkerPool {
 public:
  struct Worker {
    pid_t pid = -1;
    int fd = -1;
    uint64_t memory_limit = 0;
  };

  static WorkerPool& Get() {
    static WorkerPool* pool = new WorkerPool();
    return *pool;
  }

  int64_t PeakRssOfIdleWorkers() {
    std::lock_guard<std::mutex> lock(mutex_);
    int64_t total = 0;
    for (const Worker& worker : idle_) {
      std::FILE* status = std::fopen(absl::StrCat("/proc/", worker.pid, "/status").c_str(), "r");
      if (status == nullptr) continue;
      char line[256];
      while (std::fgets(line, sizeof(line), status) != nullptr) {
        long long kilobytes = 0;
        if (std::sscanf(line, "VmHWM: %lld kB", &kilobytes) == 1) total += kilobytes * 1024;
      }
      std::fclose(status);
    }
    return total;
  }

  absl::StatusOr<ImportedMesh> Run(const ImportRequest& request, const MeshImportOptions& options) {
    DMASK_ASSIGN_OR_RETURN(Worker worker, Acquire(options.memory_limit_bytes));
    const auto deadline =
        std::chrono::steady_clock::now() +
        std::chrono::milliseconds(static_cast<int64_t>(options.timeout_seconds * 1000));
    std::string reply;
    ReadResult result = ReadResult::kClosed;
    if (WriteMessage(worker.fd, SerializeRequest(request))) {
      result = ReadMessage(worker.fd, &reply, deadline);
    }
    if (result == ReadResult::kOk) {
      Release(worker);
      return DeserializeResult(reply, request.display);
    }
    if (result == ReadResult::kTimeout) ::kill(worker.pid, SIGKILL);
    const int status = Reap(worker);
    if (result == ReadResult::kTimeout) {
      return absl::DeadlineExceededError(absl::StrCat("importing '", request.display,
                                                      "' took over ", options.timeout_seconds,
                                                      " s (the importer hung on it)"));
    }
    if (WIFSIGNALED(status) && WTERMSIG(status) != SIGKILL) {
      const int signal = WTERMSIG(status);
      return absl::InvalidArgumentError(absl::StrCat("the importer crashed (signal ", signal, ", ",
                                                     strsignal(signal), ") on '", request.display,
                                                     "'"));
    }
    // The importer never sends itself SIGKILL (the timeout's is above): it
    // came from outside, the machine's doing.
    return absl::UnavailableError(absl::StrCat(
        WIFSIGNALED(status) ? "the importer was killed (signal 9, Killed)" : "the importer exited",
        " while importing '", request.display,
        "': the machine's doing (an out-of-memory killer or a scheduler's limit, say), not the "
        "file's"));
  }

 private:
  absl::StatusOr<Worker> Acquire(uint64_t memory_limit) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      for (size_t i = 0; i < idle_.size(); ++i) {
        if (idle_[i].memory_limit != memory_limit) continue;
        Worker worker = idle_[i];
        idle_.erase(idle_.begin() + static_cast<std::ptrdiff_t>(i));
        return worker;
      }
    }
    int fds[2];
    if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, fds) != 0) {
      return absl::UnavailableError(
          absl::StrCat("cannot create an importer socket: ", std::strerror(errno)));
    }
    const uint64_t address_limit = CurrentAddressSpace() + memory_limit;
    std::lock_guard<std::mutex> lock(mutex_);  // No fork while the pool changes.
    const pid_t pid = ::fork();
    if (pid < 0) {
      ::close(fds[0]);
      ::close(fds[1]);
      return absl::UnavailableError(
          absl::StrCat("cannot start an importer process: ", std::strerror(errno)));
    }
    if (pid == 0) WorkerLoop(fds[1], address_limit);
    ::close(fds[1]);
    return Worker{pid, fds[0], memory_limit};
  }

  void Release(const Worker& worker) {
    std::lock_guard<std::mutex> lock(mutex_);
    idle_.push_back(worker);
  }

  static int Reap(const Worker& worker) {
    ::close(worker.fd);
    int status = 0;
    while (::waitpid(worker.pid, &status, 0) < 0 && errno == EINTR) {
    }
    return status;
  }

  std::mutex mutex_;
  std::vector<Worker> idle_;
};

absl::StatusOr<ImportedMesh> Import(const ImportRequest& request,
                                    const MeshImportOptions& options) {
  if (!options.isolate) return ImportInProcess(request);
  return WorkerPool::Get().Run(request, options);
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

namespace internal {
void (*importer_fault_for_testing)(const std::string& display) = nullptr;
}  // namespace internal

bool IsImporterLoss(const absl::Status& status) {
  return status.code() == absl::StatusCode::kUnavailable;
}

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
  ImportRequest request;
  request.kind = ImportRequest::kFile;
  request.path = path;
  request.display = path;
  request.max_triangles = options.max_triangles;
  request.appearance = options.appearance ? 1 : 0;
  return Import(request, options);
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
  ImportRequest request;
  request.kind = ImportRequest::kFiles;
  request.path = NormalizeZipPath(main);
  request.display = display_path;
  request.max_triangles = options.max_triangles;
  request.appearance = options.appearance ? 1 : 0;
  request.files = files;
  return Import(request, options);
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
  ImportRequest request;
  request.kind = ImportRequest::kMemory;
  request.path = extension;
  request.display = name;
  request.max_triangles = options.max_triangles;
  request.appearance = options.appearance ? 1 : 0;
  request.files[""] = data;
  return Import(request, options);
}

int64_t ImporterPeakRssBytes() { return WorkerPool::Get().PeakRssOfIdleWorkers(); }

bool IsMeshFileName(const std::string& name) {
  // assimp's extension list, read once: an importer is costly to construct.
  static const std::set<std::string>* const kExtensions = [] {
    auto* extensions = new std::set<std::string>;
    std::string list;
    Assimp::Importer().GetExtensionList(list);  // "*.3ds;*.obj;..."
    for (absl::string_view item : absl::StrSplit(list, ';', absl::SkipEmpty())) {
      if (absl::ConsumePrefix(&item, "*.")) extensions->insert(absl::AsciiStrToLower(item));
    }
    for (const char* skipped : {"mtl", "png", "jpg", "jpeg", "txt", "bin", "json", "md"}) {
      extensions->erase(skipped);
    }
    return extensions;
  }();
  return kExtensions->count(LowerExtension(name)) > 0;
}

bool IsMeshCompanionFileName(const std::string& name) {
  static const std::set<std::string> kExtensions = {"mtl", "png", "jpg",  "jpeg", "bmp",
                                                    "tga", "tif", "tiff", "gif"};
  return kExtensions.count(LowerExtension(name)) > 0;
}

absl::Status WriteObjFile(const TriangleMesh& mesh, const std::string& path) {
  std::string text = "# Normalized to the unit bounding sphere in the Pix3D frame (dmask)\n";
  text.reserve(mesh.vertices.size() * 40 + mesh.triangles.size() * 30);
  for (const Eigen::Vector3f& v : mesh.vertices) {
    absl::StrAppendFormat(&text, "v %.6f %.6f %.6f\n", v.x(), v.y(), v.z());
  }
  for (const auto& t : mesh.triangles) {
    absl::StrAppend(&text, "f ", t[0] + 1, " ", t[1] + 1, " ", t[2] + 1, "\n");
  }
  return WriteFileAtomically(path, text);
}

}  // namespace dmask
