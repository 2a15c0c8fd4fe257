#pragma once

// File helpers: bounded reads, atomic replacement and read-only mappings.

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "util/hash.h"

namespace dmask {

// Reads a whole regular file. Fails (naming the path) when it is missing,
// not a regular file, unreadable, or larger than `max_bytes`.
absl::StatusOr<std::string> ReadFile(const std::string& path, size_t max_bytes = size_t{1} << 32);

// The XXH3-128 content hash of a whole file (util/hash.h), as ReadFile reads it.
absl::StatusOr<Hash128> HashFile(const std::string& path);

// Writes a file so that readers see either the old contents or the complete
// new ones: data goes to a temporary file beside the target, which Commit()
// fsyncs and renames over the target (and fsyncs the directory). A writer
// destroyed before Commit() removes its temporary file; a killed process
// leaves only a stray "*.tmp-*" file and the old target untouched.
// Not thread safe.
class AtomicFileWriter {
 public:
  AtomicFileWriter() = default;
  ~AtomicFileWriter();
  AtomicFileWriter(const AtomicFileWriter&) = delete;
  AtomicFileWriter& operator=(const AtomicFileWriter&) = delete;

  absl::Status Open(const std::string& path);
  absl::Status Write(const void* data, size_t size);
  absl::Status Write(std::string_view data) { return Write(data.data(), data.size()); }
  uint64_t bytes_written() const { return bytes_written_; }
  absl::Status Commit();

 private:
  std::string path_;
  std::string temp_path_;
  int fd_ = -1;
  uint64_t bytes_written_ = 0;
};

// Writes `data` to `path` through an AtomicFileWriter.
absl::Status WriteFileAtomically(const std::string& path, std::string_view data);

// A read-only shared mapping of a whole file; many processes mapping the same
// file share one copy in the page cache. Thread safe once open.
class MappedFile {
 public:
  MappedFile() = default;
  ~MappedFile();
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;
  MappedFile(MappedFile&& other) noexcept;
  MappedFile& operator=(MappedFile&& other) noexcept;

  static absl::StatusOr<MappedFile> Open(const std::string& path);

  const uint8_t* data() const { return data_; }
  size_t size() const { return size_; }
  const std::string& path() const { return path_; }

 private:
  void Reset();

  std::string path_;
  const uint8_t* data_ = nullptr;
  size_t size_ = 0;
};

// An exclusive advisory lock (flock) on `path`, created if missing, held
// until destruction: two processes, or two locks in one, never hold the same
// path. The file stays (deleting it would let two holders lock different
// files of one name). Not inherited by exec'd or forked programs that close
// their other descriptors.
class FileLock {
 public:
  FileLock() = default;
  ~FileLock();
  FileLock(const FileLock&) = delete;
  FileLock& operator=(const FileLock&) = delete;
  FileLock(FileLock&& other) noexcept;
  FileLock& operator=(FileLock&& other) noexcept;

  // UNAVAILABLE, naming `path` and `what`, when another holds it; an error
  // naming the path when it cannot be created.
  static absl::StatusOr<FileLock> TryAcquire(const std::string& path, const std::string& what);

 private:
  int fd_ = -1;
};

bool FileExists(const std::string& path);

// The folder holding `path`: "." for a bare name, "/" for a file at the root.
std::string ParentFolder(const std::string& path);

// mkdir -p; an error names the part that could not be made.
absl::Status MakeDirectories(const std::string& path);

}  // namespace dmask
