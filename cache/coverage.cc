#include "cache/coverage.h"

#include <algorithm>
#include <tuple>

#include "util/parallel.h"

namespace dmask {

Hash128 LibraryListing::Identity() const {
  Hasher128 hasher;
  hasher.UpdateField("dmask-library-v1");
  hasher.UpdatePod(static_cast<uint64_t>(entries.size()));
  for (const Entry& entry : entries) {
    hasher.UpdateField(entry.id);
    hasher.UpdatePod(entry.source_hash.high);
    hasher.UpdatePod(entry.source_hash.low);
  }
  return hasher.Finish();
}

LibraryListing ListLibraries(const std::vector<std::unique_ptr<Library>>& libraries, int threads) {
  struct Source {
    const Library* library;
    const ModelSource* model;
  };
  std::vector<Source> sources;
  for (const std::unique_ptr<Library>& library : libraries) {
    for (const ModelSource& model : library->models()) sources.push_back({library.get(), &model});
  }
  LibraryListing listing;
  listing.entries.resize(sources.size());
  ParallelFor(static_cast<int64_t>(sources.size()), threads > 0 ? threads : HardwareThreads(),
              [&](int64_t index, int) {
                const Source& source = sources[static_cast<size_t>(index)];
                LibraryListing::Entry& entry = listing.entries[static_cast<size_t>(index)];
                entry.id = source.model->id;
                entry.source_path = source.model->source_path;
                absl::StatusOr<Hash128> hash = source.library->SourceHash(*source.model);
                entry.readable = hash.ok();
                if (hash.ok()) entry.source_hash = *hash;
              });
  std::sort(listing.entries.begin(), listing.entries.end(),
            [](const LibraryListing::Entry& a, const LibraryListing::Entry& b) {
              return std::tie(a.id, a.source_hash.high, a.source_hash.low, a.source_path) <
                     std::tie(b.id, b.source_hash.high, b.source_hash.low, b.source_path);
            });
  return listing;
}

Coverage CompareCoverage(const CacheReader& cache, const LibraryListing& listing) {
  Coverage coverage;
  std::vector<bool> offered(static_cast<size_t>(cache.model_count()), false);
  for (const LibraryListing::Entry& entry : listing.entries) {
    const std::optional<int64_t> found = cache.Find(entry.id);
    if (!found) {
      coverage.missing.push_back(entry.id);
      continue;
    }
    if (offered[static_cast<size_t>(*found)]) continue;  // an id offered twice: the first
    offered[static_cast<size_t>(*found)] = true;
    const CachedModel& model = cache.model(*found);
    if (!entry.readable || model.source_hash != entry.source_hash) {
      coverage.stale.push_back(entry.id);
    }
  }
  for (int64_t i = 0; i < cache.model_count(); ++i) {
    if (!offered[static_cast<size_t>(i)]) coverage.extra.push_back(cache.model(i).id);
  }
  std::sort(coverage.extra.begin(), coverage.extra.end());
  return coverage;
}

}  // namespace dmask
