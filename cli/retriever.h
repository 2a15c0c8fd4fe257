#pragma once

// The retrieval that `dmask retrieve` and `dmask pose` ask for with --cache,
// --index and --exact, and the index options both read.

#include <memory>

#include "absl/status/statusor.h"
#include "cache/cache.h"
#include "index/exact_retrieval.h"
#include "index/gallery.h"
#include "index/mask_index.h"
#include "util/args.h"

namespace dmask {

// --descriptor, --descriptor-side, --pca, --match-size, --shortlist, --backend.
absl::StatusOr<MaskIndexOptions> IndexOptionsFromArgs(const Args& args);

struct Retriever {
  std::unique_ptr<CacheReader> cache;  // with --cache
  std::unique_ptr<MaskIndex> index;    // unless --exact on a cache
  Gallery cache_gallery;               // --exact on a cache without an index
  const Gallery* gallery = nullptr;
  RetrieveFunction retrieve;
};

// --cache FILE (with its index, or --exact) or --index FILE.
absl::StatusOr<std::unique_ptr<Retriever>> OpenRetriever(const Args& args);

}  // namespace dmask
