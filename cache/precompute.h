#pragma once

// Precompute: render the D-mask grid of every model of one or more libraries
// into a cache, reusing every model whose source hash is unchanged (from the
// existing cache or from the journal of an interrupted run). A model that
// fails to load or render is skipped with its reason; the rest still render.
// One run per cache file at a time: another is refused (UNAVAILABLE) while
// CACHE.lock is held.

#include <atomic>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "cache/cache.h"
#include "renderer/dmask_renderer.h"
#include "renderer/library.h"

namespace dmask {

struct PrecomputeOptions {
  DMaskOptions dmask;
  LibraryOptions library;
  int jobs = 0;         // worker threads over models; 0: all cores
  int shard_index = 0;  // render only models with ShardOf(id) == shard_index
  int shard_count = 1;
  // An import lost for reasons of the machine (IsImporterLoss: the importer
  // killed from outside, say) is tried this many more times, the first after
  // retry_backoff_seconds, each later one after twice the wait before; a
  // timeout is tried once more (a file that hangs every time is skipped).
  // A model still lost fails the run (UNAVAILABLE) with the cache unwritten
  // and every finished model kept in the journal.
  int retries = 2;
  double retry_backoff_seconds = 1.0;
  // A skipped model fails the run (after the cache is written with the rest).
  bool strict = false;
  static constexpr int kMaxRetries = 10;
  bool progress = true;  // a progress bar when stderr is a terminal
  // Called as each model is done (rendered, reused or skipped), from worker
  // threads, with the count done so far, the total and the model's id.
  std::function<void(int64_t done, int64_t total, const std::string& id)> on_model_done;
  // When set (and it turns true), models not yet started are left alone and
  // Precompute returns CANCELLED without touching the cache; the models
  // finished so far stay in the journal for the next run.
  const std::atomic<bool>* cancelled = nullptr;

  absl::Status Check() const;
};

// The shard a model id belongs to: stable for the id alone, so adding models
// to a library moves no other model between shards.
int ShardOf(const std::string& id, int shard_count);

struct SkippedModel {
  std::string id;
  std::string reason;
};

struct PrecomputeSummary {
  int64_t models = 0;  // in the written cache
  int64_t rendered = 0;
  int64_t reused = 0;                  // from the old cache or the journal
  std::vector<SkippedModel> skipped;   // failed to load or render, the model's doing
  int64_t retries = 0;                 // imports tried again (IsImporterLoss, timeouts)
  std::vector<LeftOutModel> left_out;  // not offered by a library
  std::vector<std::string> warnings;   // an old cache that could not be reused, say
  int64_t rays = 0;
  double seconds = 0;  // wall clock
  // Summed over workers (CPU-side wall time per phase).
  double load_seconds = 0;   // reading, parsing, normalizing
  double bvh_seconds = 0;    // building Embree scenes
  double trace_seconds = 0;  // tracing rays into masks
  double write_seconds = 0;
  std::string content_hash;
  CacheProvenance provenance;           // recorded in the cache
  int64_t peak_rss_bytes = 0;           // this process
  int64_t importer_peak_rss_bytes = 0;  // its importer processes, summed

  nlohmann::json ToJson() const;
};

absl::StatusOr<PrecomputeSummary> Precompute(const std::vector<std::string>& libraries,
                                             const std::string& cache_path,
                                             const PrecomputeOptions& options);

// Peak resident memory of this process so far.
int64_t PeakRssBytes();

}  // namespace dmask
