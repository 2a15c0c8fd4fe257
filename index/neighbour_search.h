#pragma once

// Nearest neighbours of a descriptor among a fixed set (L2 distance): the
// shortlist stage of the retrieval index. Backends:
//  - "flann": FLANN randomized k-d trees (approximate; `trees`, `checks`);
//  - "faiss-hnsw": FAISS HNSW graph (approximate; `hnsw_links`,
//    `hnsw_ef_search`);
//  - "faiss-flat": FAISS brute force (exact, the recall ceiling).
// Built from a copy of the data, deterministically for FLANN and the flat
// index (FAISS builds HNSW graphs over threads, so its graph may vary from
// run to run). Search() is thread safe.

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace dmask {

struct NeighbourSearchOptions {
  std::string backend = "flann";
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
