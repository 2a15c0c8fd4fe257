#pragma once

// A retrieval gallery: masks that each show one CAD model from one view bin,
// reduced to R×R rows for template matching (index/template_matcher.h).
// Two sources:
//  - a cache: every view of every model (an entry per grid bin);
//  - exemplars: the object masks of a dataset annotation (the paper's setting:
//    a query against the training images' masks), each with its annotated
//    CAD model and the bins of its annotated pose.
// A gallery is a value; it is immutable once made and safe to share.

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "cache/cache.h"
#include "index/query_mask.h"
#include "renderer/camera.h"
#include "util/hash.h"

namespace dmask {

struct GalleryModel {
  std::string id;
  std::string category;
};

struct GalleryEntry {
  int32_t model = 0;  // into Gallery::models
  int16_t azimuth_bin = 0;
  int16_t elevation_bin = 0;
};

struct Gallery {
  int match_size = 64;  // R
  GridSpec grid;        // the bins of the entries
  // What the gallery was made from: a cache's content hash, or the hash of an
  // annotation file and its masks. An index refuses another source.
  Hash128 source;
  std::string source_path;
  std::vector<GalleryModel> models;
  std::vector<GalleryEntry> entries;
  std::vector<uint64_t> rows;  // entries × R words

  int64_t size() const { return static_cast<int64_t>(entries.size()); }
  const uint64_t* Rows(int64_t entry) const {
    return rows.data() + static_cast<size_t>(entry) * static_cast<size_t>(match_size);
  }
  uint64_t* MutableRows(int64_t entry) {
    return rows.data() + static_cast<size_t>(entry) * static_cast<size_t>(match_size);
  }
  const std::string& Category(int64_t entry) const {
    return models[static_cast<size_t>(entries[static_cast<size_t>(entry)].model)].category;
  }
  // Sorted, distinct.
  std::vector<std::string> Categories() const;
};

// Every view of every model of `cache`.
absl::StatusOr<Gallery> GalleryFromCache(const CacheReader& cache, int match_size, int threads);

// The masks of a Pix3D annotation (dataset/pix3d.h), read relative to
// `root`, normalized like queries (`mask_options`), binned on `grid`. A
// missing or broken mask is an error naming it.
absl::StatusOr<Gallery> GalleryFromAnnotations(const std::string& annotation_path,
                                               const std::string& root, const GridSpec& grid,
                                               const QueryMaskOptions& mask_options, int match_size,
                                               int threads);

}  // namespace dmask
