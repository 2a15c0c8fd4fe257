#include "renderer/zip_archive.h"

#include <zip.h>

#include <cstring>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"

namespace dmask {

std::string NormalizeZipPath(const std::string& name) {
  std::string unified = name;
  for (char& c : unified) {
    if (c == '\\') c = '/';
  }
  std::vector<std::string> parts;
  for (absl::string_view part : absl::StrSplit(unified, '/')) {
    if (part.empty() || part == ".") continue;
    if (part == "..") {
      if (!parts.empty()) parts.pop_back();
      continue;
    }
    parts.emplace_back(part);
  }
  return absl::StrJoin(parts, "/");
}

ZipArchive::~ZipArchive() { zip_discard(archive_); }

absl::StatusOr<std::unique_ptr<ZipArchive>> ZipArchive::Open(const std::string& path) {
  int error = 0;
  zip* archive = zip_open(path.c_str(), ZIP_RDONLY, &error);
  if (archive == nullptr) {
    zip_error_t zip_error;
    zip_error_init_with_code(&zip_error, error);
    std::string reason = zip_error_strerror(&zip_error);
    zip_error_fini(&zip_error);
    if (error == ZIP_ER_NOENT) {
      return absl::NotFoundError(absl::StrCat("catalog '", path, "' does not exist"));
    }
    return absl::InvalidArgumentError(
        absl::StrCat("cannot open catalog '", path, "' as a zip file: ", reason));
  }
  return std::unique_ptr<ZipArchive>(new ZipArchive(path, archive));
}

bool ZipArchive::Contains(const std::string& name) const {
  std::lock_guard<std::mutex> lock(mutex_);
  return zip_name_locate(archive_, NormalizeZipPath(name).c_str(), 0) >= 0;
}

absl::StatusOr<std::string> ZipArchive::Read(const std::string& name, uint64_t max_bytes) const {
  const std::string entry = NormalizeZipPath(name);
  std::lock_guard<std::mutex> lock(mutex_);
  zip_stat_t info;
  zip_stat_init(&info);
  if (zip_stat(archive_, entry.c_str(), 0, &info) != 0 || !(info.valid & ZIP_STAT_SIZE)) {
    return absl::NotFoundError(absl::StrCat("catalog '", path_, "' has no entry '", entry, "'"));
  }
  if (info.size > max_bytes) {
    return absl::ResourceExhaustedError(absl::StrCat("entry '", entry, "' of '", path_, "' has ",
                                                     info.size, " bytes, over the limit of ",
                                                     max_bytes));
  }
  zip_file_t* file = zip_fopen(archive_, entry.c_str(), 0);
  if (file == nullptr) {
    return absl::InvalidArgumentError(
        absl::StrCat("cannot open entry '", entry, "' of '", path_, "': ", zip_strerror(archive_)));
  }
  std::string contents(info.size, '\0');
  const zip_int64_t got = zip_fread(file, contents.data(), contents.size());
  const bool complete = got == static_cast<zip_int64_t>(contents.size());
  std::string reason = complete ? "" : zip_file_strerror(file);
  zip_fclose(file);
  if (!complete) {
    return absl::DataLossError(
        absl::StrCat("cannot read entry '", entry, "' of '", path_, "': ", reason));
  }
  return contents;
}

std::vector<std::string> ZipArchive::List(const std::string& directory) const {
  const std::string prefix = directory.empty() ? "" : NormalizeZipPath(directory) + "/";
  std::vector<std::string> names;
  std::lock_guard<std::mutex> lock(mutex_);
  const zip_int64_t count = zip_get_num_entries(archive_, 0);
  for (zip_int64_t i = 0; i < count; ++i) {
    const char* name = zip_get_name(archive_, static_cast<zip_uint64_t>(i), 0);
    if (name == nullptr) continue;
    const std::string normalized = NormalizeZipPath(name);
    if (normalized.compare(0, prefix.size(), prefix) == 0 && name[std::strlen(name) - 1] != '/') {
      names.push_back(normalized);
    }
  }
  return names;
}

}  // namespace dmask
