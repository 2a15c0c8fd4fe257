#include "cache/precompute.h"

#include <sys/resource.h>

#include <atomic>
#include <chrono>
#include <cstring>
#include <map>
#include <mutex>
#include <thread>
#include <unordered_map>

#include "absl/strings/str_cat.h"
#include "cache/cache.h"
#include "cache/coverage.h"
#include "cache/journal.h"
#include "renderer/mesh_io.h"
#include "util/file.h"
#include "util/parallel.h"
#include "util/progress.h"
#include "util/status.h"

namespace dmask {
namespace {

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// A finished grid that a run may take instead of rendering.
struct Reusable {
  CachedModel model;
  const uint8_t* grid = nullptr;  // into the old cache or a journal entry
};

}  // namespace

absl::Status PrecomputeOptions::Check() const {
  DMASK_RETURN_IF_ERROR(dmask.Check());
  DMASK_RETURN_IF_ERROR(library.import.Check());
  if (jobs < 0 || jobs > 1024) {
    return absl::InvalidArgumentError(absl::StrCat("jobs must be in 0..1024, got ", jobs));
  }
  if (retries < 0 || retries > kMaxRetries) {
    return absl::InvalidArgumentError(
        absl::StrCat("retries must be in 0..", kMaxRetries, ", got ", retries));
  }
  if (!(retry_backoff_seconds >= 0 && retry_backoff_seconds <= 3600)) {
    return absl::InvalidArgumentError("retry backoff must be in 0..3600 s");
  }
  if (shard_count < 1 || shard_count > kMaxShards || shard_index < 0 ||
      shard_index >= shard_count) {
    return absl::InvalidArgumentError(
        absl::StrCat("shard must be K/N with 0 <= K < N, got ", shard_index, "/", shard_count));
  }
  return absl::OkStatus();
}

int ShardOf(const std::string& id, int shard_count) {
  return static_cast<int>(Checksum64(id.data(), id.size()) % static_cast<uint64_t>(shard_count));
}

int64_t PeakRssBytes() {
  rusage usage{};
  ::getrusage(RUSAGE_SELF, &usage);
  return static_cast<int64_t>(usage.ru_maxrss) * 1024;
}

nlohmann::json PrecomputeSummary::ToJson() const {
  nlohmann::json skipped_json = nlohmann::json::array();
  for (const SkippedModel& model : skipped) {
    skipped_json.push_back({{"id", model.id}, {"reason", model.reason}});
  }
  nlohmann::json left_out_json = nlohmann::json::array();
  for (const LeftOutModel& model : left_out) {
    left_out_json.push_back({{"where", model.where}, {"reason", model.reason}});
  }
  return {{"models", models},
          {"warnings", warnings},
          {"rendered", rendered},
          {"reused", reused},
          {"skipped", skipped_json},
          {"retries", retries},
          {"left_out", left_out_json},
          {"rays", rays},
          {"seconds", seconds},
          {"load_seconds", load_seconds},
          {"bvh_seconds", bvh_seconds},
          {"trace_seconds", trace_seconds},
          {"write_seconds", write_seconds},
          {"content_hash", content_hash},
          {"shard", absl::StrCat(provenance.shard_index, "/", provenance.shard_count)},
          {"library_models", provenance.library_models},
          {"library_hash", provenance.library_hash.ToHex()},
          {"peak_rss_bytes", peak_rss_bytes},
          {"importer_peak_rss_bytes", importer_peak_rss_bytes}};
}

namespace {

// One model to precompute, from the library that lists it.
struct Job {
  const Library* library;
  const ModelSource* model;
  // Its entry in the library listing, with the source hash read once there.
  const LibraryListing::Entry* listed = nullptr;
};

// Every library's models of this shard, in order; ids must be unique across
// libraries (a duplicate is skipped). `opened` keeps the libraries alive.
absl::StatusOr<std::vector<Job>> CollectJobs(const std::vector<std::string>& libraries,
                                             const PrecomputeOptions& options,
                                             std::vector<std::unique_ptr<Library>>* opened,
                                             PrecomputeSummary* summary) {
  std::vector<Job> jobs;
  std::unordered_map<std::string, std::string> owner;
  for (const std::string& path : libraries) {
    DMASK_ASSIGN_OR_RETURN(std::unique_ptr<Library> library, Library::Open(path, options.library));
    for (const LeftOutModel& left_out : library->left_out()) summary->left_out.push_back(left_out);
    for (const ModelSource& model : library->models()) {
      if (ShardOf(model.id, options.shard_count) != options.shard_index) continue;
      auto [it, inserted] = owner.emplace(model.id, path);
      if (!inserted) {
        summary->skipped.push_back(
            {model.id, absl::StrCat("duplicate id: also in '", it->second, "'")});
        continue;
      }
      jobs.push_back({library.get(), &model});
    }
    opened->push_back(std::move(library));
  }
  return jobs;
}

// What earlier runs finished: the old cache (when it was rendered with the
// same options and renderer), then the journal, whose entries win.
struct EarlierRuns {
  std::unique_ptr<CacheReader> cache;
  std::vector<JournalEntry> journal;
  std::unordered_map<std::string, Reusable> reusable;  // grids into the two above
};

EarlierRuns ReadEarlierRuns(const std::string& cache_path, const std::string& journal_path,
                            const PrecomputeOptions& options, PrecomputeSummary* summary) {
  EarlierRuns earlier;
  if (FileExists(cache_path)) {
    auto reader = CacheReader::Open(cache_path);
    if (!reader.ok()) {
      summary->warnings.emplace_back(absl::StrCat("the existing cache cannot be reused (",
                                                  reader.status().message(), "); it is replaced"));
    } else if (!SameRenderOptions((*reader)->options(), options.dmask) ||
               (*reader)->render_version() != kRenderVersion) {
      summary->warnings.emplace_back(
          "the existing cache was rendered with other options or by another renderer version; "
          "every model is rendered again");
    } else {
      earlier.cache = std::move(reader).value();
    }
  }
  earlier.journal = ReadJournal(journal_path, options.dmask);
  if (earlier.cache != nullptr) {
    for (int64_t i = 0; i < earlier.cache->model_count(); ++i) {
      auto grid = earlier.cache->Grid(i);
      if (grid.ok())
        earlier.reusable[earlier.cache->model(i).id] = {earlier.cache->model(i), *grid};
    }
  }
  for (const JournalEntry& entry : earlier.journal) {
    earlier.reusable[entry.model.id] = {entry.model, entry.grid.data()};
  }
  return earlier;
}

// What became of one model.
struct Outcome {
  bool ok = false;
  bool reused = false;
  bool lost = false;  // not ok for reasons of the machine (IsImporterLoss), after the retries
  int retries = 0;
  CachedModel model;
  std::vector<uint8_t> grid;
  std::string reason;  // when not ok
};

// One worker's renderer and the time it spent, summed over its models.
struct Worker {
  std::unique_ptr<DMaskRenderer> renderer;
  double load_seconds = 0, bvh_seconds = 0, trace_seconds = 0;
};

// `source` loaded, tried again as PrecomputeOptions says for what may be the
// machine's doing; `retries` counts the tries after the first.
absl::StatusOr<LoadedModel> LoadWithRetries(const Library& library, const ModelSource& source,
                                            const PrecomputeOptions& options, int* retries) {
  double wait = options.retry_backoff_seconds;
  bool timed_out_before = false;
  while (true) {
    absl::StatusOr<LoadedModel> loaded = library.Load(source);
    if (loaded.ok()) return loaded;
    const bool timeout = loaded.status().code() == absl::StatusCode::kDeadlineExceeded;
    const bool again =
        IsImporterLoss(loaded.status()) ? *retries < options.retries : timeout && !timed_out_before;
    if (!again) {
      if (*retries == 0) return loaded;
      return absl::Status(
          loaded.status().code(),
          absl::StrCat(loaded.status().message(), " (on each of ", *retries + 1, " tries)"));
    }
    timed_out_before = timed_out_before || timeout;
    ++*retries;
    std::this_thread::sleep_for(std::chrono::duration<double>(wait));
    wait *= 2;
  }
}

// The model of `job`: reused when an earlier run rendered the same source,
// else loaded and rendered by `worker` (the caller journals it).
Outcome RenderOrReuse(const Job& job, const std::unordered_map<std::string, Reusable>& reusable,
                      const PrecomputeOptions& options, Worker* worker) {
  const DMaskOptions& dmask = options.dmask;
  Outcome outcome;
  const ModelSource& source = *job.model;
  outcome.model.id = source.id;
  outcome.model.category = source.category;
  outcome.model.name = source.name;
  outcome.model.source_path = source.source_path;
  auto found = reusable.find(source.id);
  if (found != reusable.end()) {
    if (job.listed->readable && job.listed->source_hash == found->second.model.source_hash) {
      const CachedModel& previous = found->second.model;
      outcome.model.source_hash = previous.source_hash;
      outcome.model.stats = previous.stats;
      outcome.model.normalization = previous.normalization;
      outcome.grid.assign(found->second.grid, found->second.grid + dmask.grid_bytes());
      outcome.ok = true;
      outcome.reused = true;
      return outcome;
    }
  }
  const Clock::time_point load_start = Clock::now();
  auto loaded = LoadWithRetries(*job.library, source, options, &outcome.retries);
  worker->load_seconds += SecondsSince(load_start);
  if (!loaded.ok()) {
    outcome.reason = std::string(loaded.status().message());
    outcome.lost = IsImporterLoss(loaded.status());
    return outcome;
  }
  const Clock::time_point bvh_start = Clock::now();
  auto caster = RayCaster::Create(loaded->mesh);
  worker->bvh_seconds += SecondsSince(bvh_start);
  if (!caster.ok()) {
    outcome.reason = absl::StrCat(source.id, ": ", caster.status().message());
    return outcome;
  }
  const Clock::time_point trace_start = Clock::now();
  outcome.grid.assign(dmask.grid_bytes(), 0);
  worker->renderer->RenderGrid(**caster, loaded->mesh, outcome.grid.data());
  worker->trace_seconds += SecondsSince(trace_start);
  outcome.model.source_hash = loaded->source_hash;
  outcome.model.stats = loaded->stats;
  outcome.model.normalization = loaded->normalization;
  outcome.ok = true;
  return outcome;
}

}  // namespace

absl::StatusOr<PrecomputeSummary> Precompute(const std::vector<std::string>& libraries,
                                             const std::string& cache_path,
                                             const PrecomputeOptions& options) {
  DMASK_RETURN_IF_ERROR(options.Check());
  if (libraries.empty()) return absl::InvalidArgumentError("no library given");
  // One precompute per cache file: two would interleave their journals and
  // replace each other's cache.
  DMASK_ASSIGN_OR_RETURN(
      const FileLock lock,
      FileLock::TryAcquire(absl::StrCat(cache_path, ".lock"),
                           absl::StrCat("another precompute is writing '", cache_path,
                                        "'; give each run its own --cache")));
  const Clock::time_point start = Clock::now();
  PrecomputeSummary summary;
  std::vector<std::unique_ptr<Library>> opened;
  DMASK_ASSIGN_OR_RETURN(std::vector<Job> jobs, CollectJobs(libraries, options, &opened, &summary));
  // What this cache is a part of: the whole library's identity, so that
  // merge can tell its shards from another library's.
  const LibraryListing listing = ListLibraries(opened, options.jobs);
  summary.provenance = {options.shard_index, options.shard_count,
                        static_cast<int64_t>(listing.entries.size()), listing.Identity()};
  std::unordered_map<std::string, const LibraryListing::Entry*> listed;  // by id and path
  for (const LibraryListing::Entry& entry : listing.entries) {
    listed.emplace(absl::StrCat(entry.id, "\n", entry.source_path), &entry);
  }
  for (Job& job : jobs) {
    job.listed = listed.at(absl::StrCat(job.model->id, "\n", job.model->source_path));
  }
  const std::string journal_path = absl::StrCat(cache_path, ".partial");
  EarlierRuns earlier = ReadEarlierRuns(cache_path, journal_path, options, &summary);
  JournalWriter journal_writer;
  DMASK_RETURN_IF_ERROR(journal_writer.Open(journal_path, options.dmask));

  std::vector<Worker> workers(
      static_cast<size_t>(options.jobs > 0 ? options.jobs : HardwareThreads()));
  for (Worker& worker : workers) worker.renderer = std::make_unique<DMaskRenderer>(options.dmask);
  std::vector<Outcome> outcomes(jobs.size());
  std::unique_ptr<ProgressBar> progress;
  if (options.progress) {
    progress = std::make_unique<ProgressBar>("precompute", static_cast<int64_t>(jobs.size()));
  }
  std::mutex journal_error_mutex;
  absl::Status journal_error;
  std::atomic<int64_t> finished{0};
  ParallelFor(static_cast<int64_t>(jobs.size()), static_cast<int>(workers.size()),
              [&](int64_t index, int worker) {
                if (options.cancelled != nullptr && options.cancelled->load()) return;
                const Job& job = jobs[static_cast<size_t>(index)];
                if (progress) progress->SetNote(job.model->id);
                Outcome& outcome = outcomes[static_cast<size_t>(index)];
                outcome = RenderOrReuse(job, earlier.reusable, options,
                                        &workers[static_cast<size_t>(worker)]);
                if (outcome.ok && !outcome.reused) {
                  if (absl::Status status = journal_writer.Append(outcome.model, outcome.grid);
                      !status.ok()) {
                    std::lock_guard<std::mutex> lock(journal_error_mutex);
                    journal_error = status;
                  }
                }
                if (progress) progress->Advance();
                const int64_t done = ++finished;
                if (options.on_model_done) {
                  options.on_model_done(done, static_cast<int64_t>(jobs.size()), job.model->id);
                }
              });
  progress.reset();
  DMASK_RETURN_IF_ERROR(journal_error);
  if (options.cancelled != nullptr && options.cancelled->load()) {
    return absl::CancelledError(absl::StrCat(
        "precompute of ", cache_path, " cancelled after ", finished.load(), " of ", jobs.size(),
        " models; the rendered ones are kept in its journal for the next run"));
  }

  std::vector<const Outcome*> lost;
  for (const Outcome& outcome : outcomes) {
    summary.retries += outcome.retries;
    if (outcome.lost) lost.push_back(&outcome);
  }
  if (!lost.empty()) {
    // Not the models' doing: no cache without them, and the finished work
    // waits in the journal for the run the scheduler retries.
    return absl::UnavailableError(
        absl::StrCat(lost.size(), lost.size() == 1 ? " model" : " models",
                     " could not be imported for reasons of the machine, not of the model (first: ",
                     lost[0]->model.id, ": ", lost[0]->reason, "); ", cache_path,
                     " is left as it was, and the models finished so far are kept in ",
                     journal_path, " for the next run"));
  }
  CacheWriter writer(options.dmask);
  writer.SetProvenance(summary.provenance);
  for (Outcome& outcome : outcomes) {
    if (!outcome.ok) {
      summary.skipped.push_back({outcome.model.id, outcome.reason});
      continue;
    }
    (outcome.reused ? summary.reused : summary.rendered) += 1;
    DMASK_RETURN_IF_ERROR(writer.Add(std::move(outcome.model), std::move(outcome.grid)));
  }
  earlier.cache.reset();  // Unmap before the rename replaces the file.
  const Clock::time_point write_start = Clock::now();
  DMASK_ASSIGN_OR_RETURN(Hash128 content, writer.Write(cache_path));
  journal_writer.Remove();
  summary.write_seconds = SecondsSince(write_start);
  summary.models = static_cast<int64_t>(writer.model_count());
  summary.content_hash = content.ToHex();
  for (const Worker& worker : workers) {
    summary.rays += worker.renderer->counters().rays;
    summary.load_seconds += worker.load_seconds;
    summary.bvh_seconds += worker.bvh_seconds;
    summary.trace_seconds += worker.trace_seconds;
  }
  summary.seconds = SecondsSince(start);
  summary.peak_rss_bytes = PeakRssBytes();
  summary.importer_peak_rss_bytes = ImporterPeakRssBytes();
  if (options.strict && !summary.skipped.empty()) {
    return absl::FailedPreconditionError(absl::StrCat(
        summary.skipped.size(),
        " models skipped, which --strict refuses (first: ", summary.skipped[0].id, ": ",
        summary.skipped[0].reason, "); ", cache_path, " holds the other ", summary.models));
  }
  return summary;
}

}  // namespace dmask
