#pragma once

// Read-only access to the entries of a zip file (SweetHome3D catalogs),
// without unpacking to disk. Thread safe: reads are serialized internally
// (libzip handles are not), so parse outside the lock.

#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

struct zip;

namespace dmask {

class ZipArchive {
 public:
  ~ZipArchive();
  ZipArchive(const ZipArchive&) = delete;
  ZipArchive& operator=(const ZipArchive&) = delete;

  static absl::StatusOr<std::unique_ptr<ZipArchive>> Open(const std::string& path);

  const std::string& path() const { return path_; }
  // Entry names are compared without a leading '/'.
  bool Contains(const std::string& name) const;
  absl::StatusOr<std::string> Read(const std::string& name,
                                   uint64_t max_bytes = uint64_t{1} << 30) const;

  // Names of the entries under `directory` ("" for all), normalized.
  std::vector<std::string> List(const std::string& directory) const;

 private:
  ZipArchive(std::string path, zip* archive) : path_(std::move(path)), archive_(archive) {}

  const std::string path_;
  zip* const archive_;
  mutable std::mutex mutex_;
};

// "a/./b\\c" -> "a/b/c", without a leading '/'; ".." segments pop.
std::string NormalizeZipPath(const std::string& name);

}  // namespace dmask
