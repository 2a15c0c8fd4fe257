#pragma once

// What a cache of a set of libraries should hold, and whether a cache does:
// the listing of every model the libraries offer (before sharding) with its
// source hash, its identity (one hash that precompute records in each shard,
// so that merge can tell shards of one library from others), and a cache's
// coverage of it (missing, extra and stale models).

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "cache/cache.h"
#include "renderer/library.h"
#include "util/hash.h"

namespace dmask {

struct LibraryListing {
  struct Entry {
    std::string id;
    std::string source_path;
    Hash128 source_hash;  // zero when the source cannot be read (`readable` false)
    bool readable = false;
  };
  // Every model of every library, sorted by id, then source hash (an id
  // offered twice appears twice).
  std::vector<Entry> entries;

  // XXH3-128 over the entries (count, then each id and source hash): equal
  // for the same models with the same sources, whatever the libraries'
  // order, the folders they are mounted at or the machine.
  Hash128 Identity() const;
};

// Lists `libraries` (open), hashing every model's source on `threads`
// threads (0: all cores).
LibraryListing ListLibraries(const std::vector<std::unique_ptr<Library>>& libraries, int threads);

struct Coverage {
  std::vector<std::string> missing;  // offered by the libraries, not in the cache
  std::vector<std::string> extra;    // in the cache, not offered
  std::vector<std::string> stale;    // in both, but its source changed since (or is unreadable)
  bool exact() const { return missing.empty() && extra.empty() && stale.empty(); }
};

// How `cache` covers `listing` (ids sorted in each list).
Coverage CompareCoverage(const CacheReader& cache, const LibraryListing& listing);

}  // namespace dmask
