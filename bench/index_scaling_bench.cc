// Index scaling: galleries from 10 k to 1 M masks, made from a cache with a
// dense grid plus augmented copies of its masks (each copy: the D-mask turned
// in the image plane by a random angle in ±10°, eroded or dilated by one
// pixel at random, and normalized again like a query). For each size: index
// build time, memory, and the latency of single-threaded queries (p50 / p99,
// category given and not), the throughput of queries on every core, and how
// often the index's best model equals the exact search's on a few queries.
//
//   dmask_index_scaling_bench --cache DENSE.dmask [--sizes 10000,100000,1000000]
//       [--backends auto,flann-linear,flann-kdtree,faiss-hnsw] [--queries 300]
//       [--exact-queries 20] [--seed S] [--json-out F]

#include <sys/resource.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_split.h"
#include "bench/bench_util.h"
#include "cache/cache.h"
#include "index/exact_retrieval.h"
#include "index/gallery.h"
#include "index/mask_index.h"
#include "index/query_mask.h"
#include "renderer/mask.h"
#include "util/parallel.h"

namespace dmask {
namespace {

double PeakRssMib() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;
}

// A D-mask turned by `degrees`, eroded (−1), kept (0) or dilated (+1), then
// normalized again: packed S×S.
std::vector<uint8_t> Augment(const uint8_t* packed, int size, double degrees, int morph) {
  cv::Mat1b mask;
  cv::copyMakeBorder(UnpackMask(packed, size), mask, size / 4, size / 4, size / 4, size / 4,
                     cv::BORDER_CONSTANT, cv::Scalar(0));
  const cv::Point2f centre(mask.cols / 2.0f, mask.rows / 2.0f);
  cv::warpAffine(mask, mask, cv::getRotationMatrix2D(centre, degrees, 1.0), mask.size(),
                 cv::INTER_NEAREST);
  const cv::Mat kernel = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(3, 3));
  if (morph < 0) cv::erode(mask, mask, kernel);
  if (morph > 0) cv::dilate(mask, mask, kernel);
  QueryMaskOptions options;
  options.mask_size = size;
  auto normalized = NormalizeMask(mask, options);
  if (normalized.ok()) return std::move(normalized).value();
  return std::vector<uint8_t>(packed, packed + PackedMaskBytes(size));  // eroded away
}

int Run(int argc, char** argv) {
  const Args args = ParseArgsOrExit(
      argc, argv, {"cache", "sizes", "backends", "queries", "exact-queries", "seed", "json-out"},
      {});
  const std::string cache_path = args.Get("cache"), json_out = args.Get("json-out");
  std::vector<int64_t> sizes;
  for (const absl::string_view part :
       absl::StrSplit(args.Get("sizes", "10000,100000,1000000"), ',')) {
    int64_t size = 0;
    if (!absl::SimpleAtoi(part, &size) || size < 1) {
      std::cerr << "--sizes: expected positive integers, got '" << part << "'\n";
      return 2;
    }
    sizes.push_back(size);
  }
  const std::vector<std::string> backends =
      absl::StrSplit(args.Get("backends", "auto,flann-linear,flann-kdtree,faiss-hnsw"), ',');
  const int query_count = OrExit(args.GetInt("queries", 300, 1, 10000000));
  const int exact_queries = OrExit(args.GetInt("exact-queries", 20, 0, 10000000));
  const unsigned seed = static_cast<unsigned>(OrExit(args.GetInt("seed", 3, 0, 1 << 30)));
  auto cache = CacheReader::Open(cache_path);
  if (!cache.ok()) {
    std::cerr << cache.status() << "\n";
    return 1;
  }
  const int threads = HardwareThreads();
  const int mask_size = (*cache)->options().mask_size;
  const int views = (*cache)->options().grid.views();
  auto base = GalleryFromCache(**cache, TemplateMatchOptions().match_size, threads);
  if (!base.ok()) {
    std::cerr << base.status() << "\n";
    return 1;
  }
  const int64_t largest = *std::max_element(sizes.begin(), sizes.end());
  // The full gallery: the base masks, then rounds of augmented copies.
  const Clock::time_point augment_start = Clock::now();
  Gallery full = *base;
  const int64_t base_size = base->size();
  const size_t words = static_cast<size_t>(full.match_size);
  full.entries.resize(static_cast<size_t>(largest));
  full.rows.resize(static_cast<size_t>(largest) * words);
  ParallelFor(std::max<int64_t>(0, largest - base_size), threads, [&](int64_t i, int) {
    const int64_t entry = base_size + i;
    const int64_t source = entry % base_size;
    std::mt19937 random(seed * 1000003u + static_cast<unsigned>(entry));
    std::uniform_real_distribution<double> angle(-10, 10);
    const int morph = static_cast<int>(random() % 3) - 1;
    auto packed = (*cache)->Mask(source / views, static_cast<int>(source % views));
    const std::vector<uint8_t> copy = Augment(*packed, mask_size, angle(random), morph);
    full.entries[static_cast<size_t>(entry)] = base->entries[static_cast<size_t>(source)];
    ReduceMaskRows(copy.data(), mask_size, full.match_size, full.MutableRows(entry));
  });
  std::cerr << "gallery of " << largest << " masks (" << base_size << " rendered) made in "
            << Seconds(augment_start) << " s\n";

  // Queries: rendered masks of random base entries, turned and eroded like
  // the copies but with their own random draws, each with its category.
  std::mt19937 random(seed);
  std::uniform_real_distribution<double> angle(-10, 10);
  struct Query {
    std::vector<uint8_t> packed;
    std::string category;
    int32_t model = 0;
  };
  std::vector<Query> queries;
  auto Request = [](const Query& query, int size) {
    RetrievalRequest request;
    request.packed_query = query.packed.data();
    request.mask_size = size;
    request.category = query.category;
    return request;
  };
  for (int q = 0; q < query_count; ++q) {
    const int64_t source = static_cast<int64_t>(random() % static_cast<uint64_t>(base_size));
    auto packed = (*cache)->Mask(source / views, static_cast<int>(source % views));
    queries.push_back(
        {Augment(*packed, mask_size, angle(random), static_cast<int>(random() % 3) - 1),
         base->Category(source)});
  }

  nlohmann::json report = nlohmann::json::array();
  std::printf(
      "| gallery masks | backend | build s | gallery MiB | descriptors + search MiB | peak RSS MiB "
      "| "
      "p50 ms | p99 ms | p50 ms all | p99 ms all | queries/s on %d threads | "
      "= exact top-1 | index top-1 %% | exact top-1 |\n"
      "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
      threads);
  for (const int64_t size : sizes) {
    Gallery gallery;
    gallery.match_size = full.match_size;
    gallery.grid = full.grid;
    gallery.source = full.source;
    gallery.models = full.models;
    // Every (largest/size)-th mask, so that each size holds every category.
    gallery.entries.resize(static_cast<size_t>(size));
    gallery.rows.resize(static_cast<size_t>(size) * words);
    for (int64_t i = 0; i < size; ++i) {
      const int64_t from = i * largest / size;
      gallery.entries[static_cast<size_t>(i)] = full.entries[static_cast<size_t>(from)];
      std::copy_n(full.Rows(from), words, gallery.MutableRows(i));
    }
    const double gallery_mib = static_cast<double>(gallery.rows.size() * 8) / (1 << 20);
    // The exact answers of the first queries, once per size.
    const int checked = std::min<int>(exact_queries, static_cast<int>(queries.size()));
    std::vector<RetrievalResult> exact(static_cast<size_t>(checked));
    int exact_right = 0;
    for (int q = 0; q < checked; ++q) {
      auto result = RetrieveExact(gallery, Request(queries[static_cast<size_t>(q)], mask_size),
                                  TemplateMatchOptions(), threads);
      if (!result.ok()) {
        std::cerr << result.status() << "\n";
        return 1;
      }
      exact[static_cast<size_t>(q)] = *result;
      if (!result->per_model.empty() &&
          result->per_model[0].model == queries[static_cast<size_t>(q)].model) {
        ++exact_right;
      }
    }
    for (const std::string& backend : backends) {
      MaskIndexOptions options;
      options.search.backend = backend;
      const Clock::time_point build_start = Clock::now();
      auto index = MaskIndex::Create(gallery, options, threads);
      if (!index.ok()) {
        std::cerr << index.status() << "\n";
        return 1;
      }
      const double build_seconds = Seconds(build_start);
      std::vector<double> with_category, without;
      int index_right = 0;
      for (const Query& query : queries) {
        RetrievalRequest request = Request(query, mask_size);
        for (const bool open : {false, true}) {
          if (open) request.category.clear();
          const Clock::time_point start = Clock::now();
          auto result = (*index)->Retrieve(request);
          const double ms = 1000 * Seconds(start);
          if (!result.ok()) {
            std::cerr << result.status() << "\n";
            return 1;
          }
          (open ? without : with_category).push_back(ms);
          if (!open && !result->per_model.empty() && result->per_model[0].model == query.model) {
            ++index_right;
          }
        }
      }
      // Throughput: every core answering queries at once.
      std::atomic<int> next{0};
      const Clock::time_point burst_start = Clock::now();
      std::vector<std::thread> workers;
      workers.reserve(static_cast<size_t>(threads));
      for (int t = 0; t < threads; ++t) {
        workers.emplace_back([&] {
          for (int q = next++; q < static_cast<int>(queries.size()); q = next++) {
            (void)(*index)->Retrieve(Request(queries[static_cast<size_t>(q)], mask_size));
          }
        });
      }
      for (std::thread& worker : workers) worker.join();
      const double per_second = static_cast<double>(queries.size()) / Seconds(burst_start);
      int agree = 0;
      for (int q = 0; q < checked; ++q) {
        auto indexed = (*index)->Retrieve(Request(queries[static_cast<size_t>(q)], mask_size));
        const RetrievalResult& reference = exact[static_cast<size_t>(q)];
        if (indexed.ok() && !indexed->per_model.empty() && !reference.per_model.empty() &&
            indexed->per_model[0].model_id == reference.per_model[0].model_id) {
          ++agree;
        }
      }
      const double search_mib = static_cast<double>((*index)->search_bytes()) / (1 << 20);
      const nlohmann::json row = {{"gallery_masks", size},
                                  {"backend", backend},
                                  {"build_seconds", build_seconds},
                                  {"gallery_mib", gallery_mib},
                                  {"search_mib", search_mib},
                                  {"peak_rss_mib", PeakRssMib()},
                                  {"p50_ms", Percentile(with_category, 0.5)},
                                  {"p99_ms", Percentile(with_category, 0.99)},
                                  {"p50_ms_all_categories", Percentile(without, 0.5)},
                                  {"p99_ms_all_categories", Percentile(without, 0.99)},
                                  {"queries_per_second", per_second},
                                  {"threads", threads},
                                  {"exact_checked", checked},
                                  {"agrees_with_exact_top1", agree},
                                  {"index_top1", 100.0 * index_right / queries.size()},
                                  {"exact_top1_on_checked", exact_right}};
      report.push_back(row);
      std::printf(
          "| %lld | %s | %.1f | %.0f | %.0f | %.0f | %.3f | %.3f | %.3f | %.3f | %.0f | %d/%d | "
          "%.1f | %d/%d |\n",
          static_cast<long long>(size), backend.c_str(), build_seconds, gallery_mib, search_mib,
          PeakRssMib(), Percentile(with_category, 0.5), Percentile(with_category, 0.99),
          Percentile(without, 0.5), Percentile(without, 0.99), per_second, agree, checked,
          100.0 * index_right / static_cast<double>(queries.size()), exact_right, checked);
      std::fflush(stdout);
    }
  }
  if (!json_out.empty()) std::ofstream(json_out) << report.dump(2) << "\n";
  return 0;
}

}  // namespace
}  // namespace dmask

int main(int argc, char** argv) { return dmask::RunReportingExceptions(argc, argv, dmask::Run); }
