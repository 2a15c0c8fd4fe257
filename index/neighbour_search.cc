#include "index/neighbour_search.h"

#include <faiss/IndexFlat.h>
#include <faiss/IndexHNSW.h>

#include <algorithm>
#include <cstdlib>
#include <flann/flann.hpp>
#include <mutex>

#include "absl/strings/str_cat.h"

namespace dmask {
namespace {

constexpr unsigned kTreeSeed = 20261213;

class FlannSearch : public NeighbourSearch {
 public:
  FlannSearch(const NeighbourSearchOptions& options, bool linear, const float* data, int64_t count,
              int dims, int max_k)
      : data_(data, data + count * dims),
        count_(count),
        dims_(dims),
        max_k_(max_k),
        checks_(linear ? flann::FLANN_CHECKS_UNLIMITED : options.checks) {
    // Part of FLANN's tree building draws from std::rand: seed it, one build
    // at a time (the rest uses std::random_device, see the header).
    static std::mutex flann_mutex;
    std::lock_guard<std::mutex> lock(flann_mutex);
    std::srand(kTreeSeed);
    const flann::Matrix<float> matrix(data_.data(), static_cast<size_t>(count),
                                      static_cast<size_t>(dims));
    if (linear) {
      index_ = std::make_unique<flann::Index<flann::L2<float>>>(matrix, flann::LinearIndexParams());
    } else {
      index_ = std::make_unique<flann::Index<flann::L2<float>>>(
          matrix, flann::KDTreeIndexParams(options.trees));
    }
    index_->buildIndex();
  }

  std::vector<int64_t> Search(const float* query, int k) const override {
    const size_t wanted = static_cast<size_t>(std::min<int64_t>({k, max_k_, count_}));
    if (wanted == 0) return {};
    std::vector<size_t> indices(wanted);
    std::vector<float> distances(wanted);
    flann::Matrix<size_t> index_matrix(indices.data(), 1, wanted);
    flann::Matrix<float> distance_matrix(distances.data(), 1, wanted);
    index_->knnSearch(
        flann::Matrix<float>(const_cast<float*>(query), 1, static_cast<size_t>(dims_)),
        index_matrix, distance_matrix, wanted, flann::SearchParams(checks_));
    std::vector<int64_t> positions;
    positions.reserve(wanted);
    for (const size_t index : indices) {
      // FLANN leaves slots it could not fill at their initial value.
      if (index < static_cast<size_t>(count_)) positions.push_back(static_cast<int64_t>(index));
    }
    return positions;
  }

  int64_t structure_bytes() const override { return static_cast<int64_t>(index_->usedMemory()); }

 private:
  std::vector<float> data_;
  int64_t count_;
  int dims_;
  int max_k_;
  int checks_;
  std::unique_ptr<flann::Index<flann::L2<float>>> index_;
};

class FaissSearch : public NeighbourSearch {
 public:
  FaissSearch(std::unique_ptr<faiss::Index> index, int64_t count, int max_k, int64_t extra_bytes)
      : index_(std::move(index)), count_(count), max_k_(max_k), extra_bytes_(extra_bytes) {}

  std::vector<int64_t> Search(const float* query, int k) const override {
    const int64_t wanted = std::min<int64_t>({k, max_k_, count_});
    if (wanted == 0) return {};
    std::vector<faiss::Index::idx_t> labels(static_cast<size_t>(wanted));
    std::vector<float> distances(static_cast<size_t>(wanted));
    index_->search(1, query, wanted, distances.data(), labels.data());
    std::vector<int64_t> positions;
    for (const faiss::Index::idx_t label : labels) {
      if (label >= 0) positions.push_back(label);
    }
    return positions;
  }

  int64_t structure_bytes() const override { return extra_bytes_; }

 private:
  std::unique_ptr<faiss::Index> index_;
  int64_t count_;
  int max_k_;
  int64_t extra_bytes_;
};

}  // namespace

absl::Status NeighbourSearchOptions::Check() const {
  if (backend != "auto" && backend != "flann-linear" && backend != "flann-kdtree" &&
      backend != "faiss-hnsw" && backend != "faiss-flat") {
    return absl::InvalidArgumentError(
        absl::StrCat("unknown search backend '", backend,
                     "' (known: auto, flann-linear, flann-kdtree, faiss-hnsw, faiss-flat)"));
  }
  if (trees < 1 || trees > 64 || checks < 1 || hnsw_links < 2 || hnsw_ef_search < 1 ||
      auto_exact_limit < 0) {
    return absl::InvalidArgumentError(
        "search trees, checks, HNSW links, ef_search and the exact limit must be positive");
  }
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<NeighbourSearch>> NeighbourSearch::Create(
    const NeighbourSearchOptions& options, const float* data, int64_t count, int dims, int max_k) {
  if (absl::Status status = options.Check(); !status.ok()) return status;
  if (count < 1 || dims < 1 || max_k < 1) {
    return absl::InvalidArgumentError("a neighbour search needs data and a positive k");
  }
  std::string backend = options.backend;
  if (backend == "auto")
    backend = count <= options.auto_exact_limit ? "flann-linear" : "flann-kdtree";
  if (backend == "flann-linear" || backend == "flann-kdtree") {
    return std::unique_ptr<NeighbourSearch>(
        new FlannSearch(options, backend == "flann-linear", data, count, dims, max_k));
  }
  try {
    if (backend == "faiss-flat") {
      auto index = std::make_unique<faiss::IndexFlatL2>(dims);
      index->add(count, data);
      return std::unique_ptr<NeighbourSearch>(new FaissSearch(std::move(index), count, max_k, 0));
    }
    auto index = std::make_unique<faiss::IndexHNSWFlat>(dims, options.hnsw_links);
    index->hnsw.efSearch = std::max(options.hnsw_ef_search, max_k);
    index->add(count, data);
    const int64_t graph_bytes =
        static_cast<int64_t>(index->hnsw.neighbors.size() * sizeof(faiss::HNSW::storage_idx_t) +
                             index->hnsw.offsets.size() * sizeof(size_t));
    return std::unique_ptr<NeighbourSearch>(
        new FaissSearch(std::move(index), count, max_k, graph_bytes));
  } catch (const std::exception& error) {
    return absl::InternalError(absl::StrCat("FAISS failed: ", error.what()));
  }
}

}  // namespace dmask
