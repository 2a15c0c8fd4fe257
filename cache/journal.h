#pragma once

// The precompute journal ("CACHE.partial"): every model a run finishes is
// appended here at once, so a run that is killed loses no finished work; the
// next run reuses what the journal holds (when its source hash still
// matches) and removes the journal once the cache is written. Each record
// carries its own checksum; a torn last record is ignored.

#include <cstdio>
#include <mutex>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "cache/cache.h"

namespace dmask {

struct JournalEntry {
  CachedModel model;
  std::vector<uint8_t> grid;
};

// Reads the valid records of a journal made with `options`; records made
// with other options are skipped. A missing journal reads as empty.
std::vector<JournalEntry> ReadJournal(const std::string& path, const DMaskOptions& options);

// Appends records. Thread safe.
class JournalWriter {
 public:
  ~JournalWriter();
  absl::Status Open(const std::string& path, const DMaskOptions& options);
  absl::Status Append(const CachedModel& model, const std::vector<uint8_t>& grid);
  // Closes and deletes the journal (after the cache is safely written).
  void Remove();

 private:
  std::mutex mutex_;
  std::string path_;
  DMaskOptions options_;
  std::FILE* file_ = nullptr;
};

}  // namespace dmask
