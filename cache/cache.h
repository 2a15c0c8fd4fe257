#pragma once

// The D-mask cache: one file per library holding every model's grid of
// bit-packed D-masks with the render options they were made with. The format
// is documented in docs/cache-format.md.
//
// CacheWriter builds a cache in memory and writes it atomically (readers see
// the old file or the complete new one). CacheReader maps a cache read-only,
// so processes share one copy; opening checks the header, model table and
// strings, and each mask is checked against its own checksum when read, so
// any damage is reported with the record it hit, never a crash.

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <unordered_map>
#include <vector>

#include "absl/status/statusor.h"
#include "renderer/dmask_renderer.h"
#include "renderer/mesh.h"
#include "util/file.h"
#include "util/hash.h"

namespace dmask {

// Bumped whenever the renderer's output for the same options changes, so
// that caches made by an older renderer are not reused.
constexpr uint32_t kRenderVersion = 1;

struct CachedModel {
  std::string id;
  std::string category;
  std::string name;
  std::string source_path;
  Hash128 source_hash;
  MeshStats stats;
  Normalization normalization;
};

// Which part of which library a cache holds, as precompute records it:
// merge refuses shards that do not make one whole library, and `dmask
// verify --library` compares a cache with the library it should cover.
// The most shards a library may be split into (--shard K/N).
constexpr int kMaxShards = 1 << 20;

struct CacheProvenance {
  int shard_index = 0;
  int shard_count = 0;         // N of --shard K/N (1: the whole library); 0: not recorded
  int64_t library_models = 0;  // models the libraries offered, before sharding
  Hash128 library_hash;        // LibraryListing::Identity() (cache/coverage.h) of them

  bool recorded() const { return shard_count > 0; }
};

// Thread safe once open; the file must not be modified while open (the
// writer replaces it by rename, which is safe).
class CacheReader {
 public:
  static absl::StatusOr<std::unique_ptr<CacheReader>> Open(const std::string& path);

  const std::string& path() const { return file_.path(); }
  const DMaskOptions& options() const { return options_; }
  uint32_t render_version() const { return render_version_; }
  // Not recorded in caches written before 2026-12-22 or by CacheWriter
  // without SetProvenance().
  const CacheProvenance& provenance() const { return provenance_; }
  // Hash of the grid spec and every model's id, category, name and masks:
  // equal hashes mean equal contents, whatever the file paths.
  const Hash128& content_hash() const { return content_hash_; }
  uint64_t file_bytes() const { return file_.size(); }

  int64_t model_count() const { return static_cast<int64_t>(models_.size()); }
  const CachedModel& model(int64_t index) const { return models_[static_cast<size_t>(index)]; }
  std::optional<int64_t> Find(const std::string& id) const;

  // The packed mask of one view (options().mask_bytes() bytes inside the
  // mapping), after checking its checksum.
  absl::StatusOr<const uint8_t*> Mask(int64_t model, int view) const;
  // All views of one model, each checked.
  absl::StatusOr<const uint8_t*> Grid(int64_t model) const;
  // All views of one model as stored, not checked again: for a caller that
  // has Verify()'d this cache (the file does not change while open) and
  // reads whole grids per query. `model` must be in range.
  const uint8_t* UncheckedGrid(int64_t model) const;

  // Checks every mask and recomputes the content hash. The first problem
  // found is returned, naming the record; `problems` (optional) gets all.
  absl::Status Verify(std::vector<std::string>* problems = nullptr) const;

 private:
  CacheReader() = default;
  absl::Status Parse();
  absl::Status CheckMask(int64_t model, int view) const;
  const uint8_t* MaskData(int64_t model, int view) const;

  MappedFile file_;
  DMaskOptions options_;
  uint32_t render_version_ = 0;
  CacheProvenance provenance_;
  Hash128 content_hash_;
  std::vector<CachedModel> models_;
  std::unordered_map<std::string, int64_t> by_id_;
  uint64_t masks_offset_ = 0;
  uint64_t checksums_offset_ = 0;
};

// Collects models and writes a cache. Models are stored sorted by id, so the
// same models give the same bytes whatever order they were added in.
// Not thread safe.
class CacheWriter {
 public:
  explicit CacheWriter(const DMaskOptions& options) : options_(options) {}

  // `grid` holds options.grid_bytes() bytes. Fails on a duplicate id.
  absl::Status Add(CachedModel model, std::vector<uint8_t> grid);
  size_t model_count() const { return entries_.size(); }
  bool Contains(const std::string& id) const { return ids_.count(id) > 0; }
  // What the cache says it holds (default: not recorded).
  void SetProvenance(const CacheProvenance& provenance) { provenance_ = provenance; }

  // Writes atomically to `path`; returns the content hash.
  absl::StatusOr<Hash128> Write(const std::string& path) const;

 private:
  struct Entry {
    CachedModel model;
    std::vector<uint8_t> grid;
  };
  const DMaskOptions options_;
  CacheProvenance provenance_;
  std::vector<Entry> entries_;
  std::unordered_map<std::string, size_t> ids_;
};

// True when two option sets render the same masks.
bool SameRenderOptions(const DMaskOptions& a, const DMaskOptions& b);

// Feeds everything that decides the masks (render options, renderer version)
// into `hasher`.
void HashRenderOptions(const DMaskOptions& options, uint32_t render_version, Hasher128* hasher);

}  // namespace dmask
