#pragma once

// The retrieval index of a cache: a descriptor of every gallery mask (every
// view of every model) in FLANN randomized k-d trees, one forest per
// category and one over all. A query's descriptor finds a shortlist, and
// multi-scale template matching (index/template_matcher.h) reranks it, so
// scores mean what the exact retrieval's mean.
//
// Descriptor: the mask area-averaged to D×D cells (D = 16 by default): each
// value is the covered fraction of its cell, compared by L2 distance.
//
// The index file holds the descriptors and the content hash of the cache it
// was built from; Load() refuses it when the cache has changed since. The
// k-d trees are rebuilt at load with a fixed seed (well under a second for
// the default catalogs), so results are deterministic. Thread safe once
// loaded; Retrieve() may run concurrently.

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "cache/cache.h"
#include "index/exact_retrieval.h"
#include "index/template_matcher.h"

namespace dmask {

struct MaskIndexOptions {
  int descriptor_side = 16;  // D
  int trees = 4;             // randomized k-d trees per forest
  int checks = 256;          // leaves visited per query
  int shortlist = 64;        // candidates reranked by template matching
  TemplateMatchOptions matching;

  absl::Status Check() const;
};

// Area fractions of D×D cells of a packed S×S mask.
std::vector<float> MaskDescriptor(const uint8_t* packed, int mask_size, int side);

class MaskIndex {
 public:
  ~MaskIndex();

  // Computes every gallery descriptor of `cache` and writes the index file.
  static absl::Status Build(const CacheReader& cache, const std::string& path,
                            const MaskIndexOptions& options, int threads);
  // Loads an index for `cache`, which must outlive it.
  static absl::StatusOr<std::unique_ptr<MaskIndex>> Load(const std::string& path,
                                                         const CacheReader& cache,
                                                         const MaskIndexOptions& options);

  absl::StatusOr<RetrievalResult> Retrieve(const RetrievalRequest& request) const;

  int64_t size() const { return count_; }

 private:
  struct Forest;
  MaskIndex(const CacheReader& cache, const MaskIndexOptions& options);

  const CacheReader& cache_;
  MaskIndexOptions options_;
  int64_t count_ = 0;
  int dims_ = 0;
  std::vector<float> descriptors_;  // count × dims, entry = model·views + view
  std::map<std::string, std::unique_ptr<Forest>> forests_;  // "" = all categories
};

// "CACHE.index": where `dmask index build` puts the index of CACHE.
std::string DefaultIndexPath(const std::string& cache_path);

}  // namespace dmask
