#pragma once

// The retrieval index of a gallery (index/gallery.h): a descriptor of every
// gallery mask (index/descriptor.h) in a nearest-neighbour structure, one per
// category and one over all (index/neighbour_search.h). A query's descriptor
// finds a shortlist, and multi-scale template matching
// (index/template_matcher.h) reranks it, so scores mean what the exact
// retrieval's mean, and the index returns the exact retrieval's answer
// whenever that answer is in the shortlist.
//
// The index file (docs/index-format.md) holds the gallery (masks at R×R),
// the descriptors and the identity of the source the gallery was made from;
// LoadForCache() refuses an index whose cache has changed since. Search
// structures are rebuilt at load (well under a second for the default
// catalogs). Thread safe once made; Retrieve() may run concurrently.

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "cache/cache.h"
#include "index/descriptor.h"
#include "index/exact_retrieval.h"
#include "index/gallery.h"
#include "index/neighbour_search.h"
#include "index/template_matcher.h"

namespace dmask {

struct MaskIndexOptions {
  DescriptorOptions descriptor;  // used when building; a loaded index keeps its own
  NeighbourSearchOptions search;
  int shortlist = 16;             // candidates reranked by template matching
  TemplateMatchOptions matching;  // match_size is the gallery's

  absl::Status Check() const;
};

class MaskIndex {
 public:
  ~MaskIndex();

  // Computes the descriptors of `gallery` on `threads` threads.
  static absl::StatusOr<std::unique_ptr<MaskIndex>> Create(Gallery gallery,
                                                           const MaskIndexOptions& options,
                                                           int threads);
  // Writes the index file atomically.
  absl::Status Save(const std::string& path) const;
  static absl::StatusOr<std::unique_ptr<MaskIndex>> Load(const std::string& path,
                                                         const MaskIndexOptions& options);
  // Load(), then refuses the index unless it was built from `cache` as it is.
  static absl::StatusOr<std::unique_ptr<MaskIndex>> LoadForCache(const std::string& path,
                                                                 const CacheReader& cache,
                                                                 const MaskIndexOptions& options);

  absl::StatusOr<RetrievalResult> Retrieve(const RetrievalRequest& request) const;
  // The shortlist alone: gallery entries, nearest descriptor first.
  absl::StatusOr<std::vector<int64_t>> Shortlist(const RetrievalRequest& request) const;

  const Gallery& gallery() const { return gallery_; }
  const DescriptorOptions& descriptor_options() const { return options_.descriptor; }
  // Descriptors and search structures, without the gallery masks.
  int64_t search_bytes() const;

 private:
  struct Category;
  MaskIndex(Gallery gallery, const MaskIndexOptions& options);
  absl::Status BuildSearch();
  std::vector<float> QueryDescriptor(const TemplateMatcher::Query& query) const;
  std::vector<int64_t> ShortlistOf(const TemplateMatcher::Query& query,
                                   const std::string& category) const;

  Gallery gallery_;
  MaskIndexOptions options_;
  Projection projection_;                                        // empty without PCA
  std::vector<float> descriptors_;                               // gallery size × dims
  std::map<std::string, std::unique_ptr<Category>> categories_;  // "" = all
};

// "CACHE.index": where `dmask index build` puts the index of CACHE.
std::string DefaultIndexPath(const std::string& cache_path);

}  // namespace dmask
