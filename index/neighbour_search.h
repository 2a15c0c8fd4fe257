#pragma once

// Nearest neighbours of a descriptor among a fixed set (L2 distance): the
// shortlist stage of the retrieval index. Backends:
//  - "flann-linear": FLANN brute force (exact, deterministic);
//  - "flann-kdtree": FLANN randomized k-d trees (approximate; `trees`,
//    `checks`). Debian's FLANN 1.9 shuffles with std::random_device while
//    building, so two builds may return different neighbours;
//  - "faiss-hnsw": FAISS HNSW graph (approximate; `hnsw_links`,
//    `hnsw_ef_search`), built over threads, so it may vary between builds;
//  - "faiss-flat": FAISS brute force (exact, deterministic);
//  - "auto" (default): flann-linear up to `auto_exact_limit` rows, where an
//    exact search is fast (about 2 ms p99 at 135 000 rows on one core) and
//    answers the same every time, flann-kdtree above, the fastest to build
//    and to search of the approximate ones at 1 M masks (bench/RESULTS.md).
//    200 000 holds a real library on a fine grid: Pix3D's 561 chairs on
//    24 × 10 views are 134 640 masks.
// Built from a copy of the data. Search() is thread safe.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace dmask {

struct NeighbourSearchOptions {
  std::string backend = "auto";
  int64_t auto_exact_limit = 200000;
  int trees = 4;             // flann: randomized k-d trees
  int checks = 256;          // flann: leaves visited per query
  int hnsw_links = 32;       // faiss-hnsw: graph degree (M)
  int hnsw_ef_search = 128;  // faiss-hnsw: candidate list length while searching

  absl::Status Check() const;
};

class NeighbourSearch {
 public:
  virtual ~NeighbourSearch() = default;

  // `data`: count × dims floats, copied. Searches return at most `max_k`.
  static absl::StatusOr<std::unique_ptr<NeighbourSearch>> Create(
      const NeighbourSearchOptions& options, const float* data, int64_t count, int dims, int max_k);

  // Positions (rows of the data) of the min(k, max_k, count) nearest rows,
  // nearest first.
  virtual std::vector<int64_t> Search(const float* query, int k) const = 0;
  // Bytes held beyond the data itself (trees, graph).
  virtual int64_t structure_bytes() const = 0;
};

}  // namespace dmask
