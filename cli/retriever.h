#pragma once

// The retrieval that `dmask retrieve` and `dmask pose` ask for with --cache,
// --index and --exact, and the index options both read.

#include <memory>

#include "absl/status/statusor.h"
#include "cache/cache.h"
#include "index/exact_retrieval.h"
#include "index/gallery.h"
#include "index/mask_index.h"
#include "util/flags.h"
#include "util/parallel.h"

namespace dmask {

// --descriptor, --descriptor-side, --pca, --match-size, --shortlist and
// --backend bound to `options` (index build).
void BindIndexOptions(Flags* flags, MaskIndexOptions* options);

// What retrieve and pose read to open a retrieval.
struct RetrieverOptions {
  std::string cache;  // with its index, or --exact
  std::string index;  // empty: CACHE.index
  bool exact = false;
  int jobs = HardwareThreads();
  MaskIndexOptions index_options;  // --shortlist and --backend
};

// --cache, --index, --exact, --jobs, --shortlist and --backend bound to `options`.
void BindRetriever(Flags* flags, RetrieverOptions* options);

struct Retriever {
  std::unique_ptr<CacheReader> cache;  // with --cache
  std::unique_ptr<MaskIndex> index;    // unless --exact on a cache
  Gallery cache_gallery;               // --exact on a cache without an index
  const Gallery* gallery = nullptr;
  RetrieveFunction retrieve;
};

// --cache FILE (with its index, or --exact) or --index FILE.
absl::StatusOr<std::unique_ptr<Retriever>> OpenRetriever(const RetrieverOptions& options);

}  // namespace dmask
