// dmask render, precompute, verify, info, export, merge, sheet: D-mask grids and caches.

#include <glob.h>

#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "cache/cache.h"
#include "cache/coverage.h"
#include "cache/export.h"
#include "cache/merge.h"
#include "cache/precompute.h"
#include "cli/commands.h"
#include "codec/image_io.h"
#include "renderer/library.h"
#include "renderer/mask.h"
#include "renderer/mesh_io.h"
#include "util/args.h"
#include "util/file.h"
#include "util/flags.h"
#include "util/parallel.h"
#include "util/status.h"

namespace dmask {
namespace {

constexpr char kDefaultCatalogs[] = "/usr/share/sweethome3d/furniture/*.sh3f";

std::vector<std::string> DefaultCatalogs() {
  std::vector<std::string> paths;
  glob_t matches{};
  if (::glob(kDefaultCatalogs, 0, nullptr, &matches) == 0) {
    for (size_t i = 0; i < matches.gl_pathc; ++i) paths.emplace_back(matches.gl_pathv[i]);
  }
  ::globfree(&matches);
  return paths;
}

nlohmann::json OptionsJson(const DMaskOptions& options) {
  return {{"azimuth_bins", options.grid.azimuth_bins},
          {"elevation_bins", options.grid.elevation_bins},
          {"mask_size", options.mask_size},
          {"distance", options.distance},
          {"supersampling", options.supersampling}};
}

struct RenderState {
  DMaskOptions dmask;
  MeshImportOptions import;
  std::string out, sheet;
  int jobs = HardwareThreads();
  bool json = false;
};

void BindRender(Flags* flags, RenderState* state) {
  flags->String("out", &state->out, "DIR", "where the masks go").Required();
  BindGrid(flags, &state->dmask);
  BindImport(flags, "refuse", &state->import);
  flags->String("sheet", &state->sheet, "PNG", "also write a contact sheet");
  BindJobs(flags, &state->jobs, "threads");
  flags->Switch("json", &state->json, "print the summary as JSON");
}

absl::Status RunRender(const Args& args, RenderState& state) {
  if (args.positionals().size() != 1) {
    return UsageError("render takes exactly one MESH");
  }
  const DMaskOptions& options = state.dmask;
  DMASK_RETURN_IF_ERROR(CheckedOptions(options));
  DMASK_RETURN_IF_ERROR(CheckedOptions(state.import));
  const std::string& path = args.positionals()[0];
  DMASK_ASSIGN_OR_RETURN(ImportedMesh imported, ImportMeshFile(path, state.import));
  const LoadedModel model = FinishLoad(std::move(imported), Hash128{});
  std::vector<uint8_t> grid;
  RenderCounters counters;
  DMASK_RETURN_IF_ERROR(RenderDMaskGrid(model.mesh, options, state.jobs, &grid, &counters));
  const std::string& out = state.out;
  DMASK_RETURN_IF_ERROR(WriteGridPngs(grid.data(), options, out));
  if (!state.sheet.empty()) {
    DMASK_RETURN_IF_ERROR(WriteImage(state.sheet, ContactSheet(grid.data(), options, path)));
  }
  const nlohmann::json summary = {{"mesh", path},
                                  {"out", out},
                                  {"triangles", model.stats.triangles},
                                  {"dropped_points_lines", model.stats.dropped_points_lines},
                                  {"dropped_degenerate", model.stats.dropped_degenerate},
                                  {"dropped_nonfinite", model.stats.dropped_nonfinite},
                                  {"masks", options.grid.views()},
                                  {"rays", counters.rays},
                                  {"options", OptionsJson(options)}};
  if (state.json) {
    PrintJson(summary);
  } else {
    std::cout << "rendered " << options.grid.views() << " masks of " << path << " ("
              << model.stats.triangles << " triangles) into " << out << "\n";
  }
  return absl::OkStatus();
}

absl::Status ParseShard(const std::string& text, int* index, int* count) {
  const std::vector<std::string> parts = absl::StrSplit(text, '/');
  if (parts.size() != 2 || !absl::SimpleAtoi(parts[0], index) ||
      !absl::SimpleAtoi(parts[1], count) || *count < 1 || *index < 0 || *index >= *count) {
    return UsageError(
        absl::StrCat("--shard must be K/N with 0 <= K < N (K counts from 0), got '", text, "'"));
  }
  return absl::OkStatus();
}

// Which models the libraries offer: the category table and whether
// entries it maps to no Pix3D category are kept (precompute, verify).
struct LibrarySelection {
  std::string category_map;  // a TSV; empty: the built-in table
  bool include_unmapped = false;
  std::optional<CategoryMap> map;  // read from category_map by Apply
};

void BindLibrarySelection(Flags* flags, LibrarySelection* selection) {
  flags
      ->String("category-map", &selection->category_map, "TSV",
               "replace the built-in catalog category table")
      .Switch("include-unmapped", &selection->include_unmapped,
              "keep catalog entries that fit no Pix3D category");
}

// The selection into `options` (which then points into `selection`).
absl::Status ApplyLibrarySelection(LibrarySelection& selection, LibraryOptions* options) {
  options->include_unmapped = selection.include_unmapped;
  if (!selection.category_map.empty()) {
    DMASK_ASSIGN_OR_RETURN(std::string text, ReadFile(selection.category_map, 16 << 20));
    DMASK_ASSIGN_OR_RETURN(selection.map, CategoryMap::Parse(text, selection.category_map));
    options->category_map = &*selection.map;
  }
  return absl::OkStatus();
}

// LIBRARY... as given, or the default catalogs.
absl::StatusOr<std::vector<std::string>> LibrariesOrDefault(std::vector<std::string> libraries) {
  if (!libraries.empty()) return libraries;
  libraries = DefaultCatalogs();
  if (libraries.empty()) {
    return absl::NotFoundError(absl::StrCat("no LIBRARY given and no default catalogs at ",
                                            kDefaultCatalogs,
                                            " (apt-get install sweethome3d-furniture)"));
  }
  return libraries;
}

struct PrecomputeState {
  std::string cache;
  PrecomputeOptions options;
  LibrarySelection selection;
  bool list_left_out = false;
  bool json = false;
};

void BindPrecompute(Flags* flags, PrecomputeState* state) {
  PrecomputeOptions& options = state->options;
  flags->String("cache", &state->cache, "FILE", "the cache to write").Required();
  BindGrid(flags, &options.dmask);
  BindJobs(flags, &options.jobs, "worker threads");
  flags->Custom("shard", "K/N", "only models whose id hashes to shard K of N (0 <= K < N)",
                [&options](const std::string& text) {
                  return ParseShard(text, &options.shard_index, &options.shard_count);
                });
  BindLibrarySelection(flags, &state->selection);
  BindImport(flags, "skip", &options.library.import);
  flags
      ->Int("retries", &options.retries, 0, PrecomputeOptions::kMaxRetries,
            "tries again of an import lost to the machine (the importer killed from outside, "
            "say), waiting 1 s, then twice as long each time; a model still lost fails the run "
            "with exit status 75, its finished models kept for the next run")
      .Switch("strict", &options.strict,
              "fail (exit status 1) when any model is skipped, after writing the cache with the "
              "rest")
      .Switch("list-left-out", &state->list_left_out,
              "list entries the libraries left out, with reasons")
      .Switch("json", &state->json, "print the summary as JSON");
}

absl::Status RunPrecompute(const Args& args, PrecomputeState& state) {
  PrecomputeOptions& options = state.options;
  DMASK_RETURN_IF_ERROR(CheckedOptions(options.dmask));
  DMASK_RETURN_IF_ERROR(CheckedOptions(options.library.import));
  DMASK_RETURN_IF_ERROR(CheckedOptions(options));
  DMASK_RETURN_IF_ERROR(ApplyLibrarySelection(state.selection, &options.library));
  DMASK_ASSIGN_OR_RETURN(const std::vector<std::string> libraries,
                         LibrariesOrDefault(args.positionals()));
  DMASK_ASSIGN_OR_RETURN(PrecomputeSummary summary, Precompute(libraries, state.cache, options));
  if (state.json) {
    nlohmann::json json = summary.ToJson();
    json["cache"] = state.cache;
    json["libraries"] = libraries;
    PrintJson(json);
    return absl::OkStatus();
  }
  std::cout << "cache " << state.cache << ": " << summary.models << " models (" << summary.rendered
            << " rendered, " << summary.reused << " reused, " << summary.skipped.size()
            << " skipped, " << summary.left_out.size() << " left out by the libraries) in "
            << summary.seconds << " s\n";
  std::cout << "  time summed over workers: load " << summary.load_seconds << " s, bvh "
            << summary.bvh_seconds << " s, trace " << summary.trace_seconds << " s; write "
            << summary.write_seconds << " s; " << summary.rays << " rays; peak memory "
            << summary.peak_rss_bytes / (1 << 20) << " MiB (importers "
            << summary.importer_peak_rss_bytes / (1 << 20) << " MiB)\n";
  for (const std::string& warning : summary.warnings) std::cout << "  warning: " << warning << "\n";
  for (const SkippedModel& skipped : summary.skipped) {
    std::cout << "  skipped " << skipped.id << ": " << skipped.reason << "\n";
  }
  if (state.list_left_out) {
    for (const LeftOutModel& left_out : summary.left_out) {
      std::cout << "  left out " << left_out.where << ": " << left_out.reason << "\n";
    }
  }
  return absl::OkStatus();
}

// What verify, info, export, merge and sheet read; each binds its own.
struct CacheFileState {
  std::string cache, out, model;
  bool models = false, json = false;
};

void BindCacheFlag(Flags* flags, CacheFileState* state) {
  flags->String("cache", &state->cache, "FILE", "the cache").Required();
}
void BindJsonFlag(Flags* flags, CacheFileState* state) {
  flags->Switch("json", &state->json, "print the result as JSON");
}
struct VerifyState {
  CacheFileState file;
  std::vector<std::string> libraries;  // empty: the checksums only
  LibrarySelection selection;
  int jobs = HardwareThreads();
};

void BindVerify(Flags* flags, VerifyState* state) {
  BindCacheFlag(flags, &state->file);
  flags->Repeated("library", &state->libraries, "L",
                  "also whether the cache holds exactly this library's models, each from its "
                  "source as it is now (repeatable; as precompute was given them)");
  BindLibrarySelection(flags, &state->selection);
  BindJobs(flags, &state->jobs, "threads hashing the library's sources");
  BindJsonFlag(flags, &state->file);
}
void BindInfo(Flags* flags, CacheFileState* state) {
  BindCacheFlag(flags, state);
  flags->Switch("models", &state->models, "also each model");
  BindJsonFlag(flags, state);
}
void BindExport(Flags* flags, CacheFileState* state) {
  BindCacheFlag(flags, state);
  flags->String("out", &state->out, "DIR", "where the PNGs go").Required();
  BindJsonFlag(flags, state);
}
void BindMerge(Flags* flags, CacheFileState* state) {
  flags->String("out", &state->out, "FILE", "the merged cache").Required();
  BindJsonFlag(flags, state);
}
void BindSheet(Flags* flags, CacheFileState* state) {
  BindCacheFlag(flags, state);
  flags->String("model", &state->model, "ID", "the model").Default("the first");
  flags->String("out", &state->out, "PNG", "the sheet").Required();
  BindJsonFlag(flags, state);
}

// The ids of `ids`, the first few, as one line.
std::string IdsText(const std::vector<std::string>& ids) {
  constexpr size_t kShown = 5;
  std::string text;
  for (size_t i = 0; i < ids.size() && i < kShown; ++i) {
    absl::StrAppend(&text, i > 0 ? ", " : "", ids[i]);
  }
  if (ids.size() > kShown) absl::StrAppend(&text, ", ... (", ids.size() - kShown, " more)");
  return text;
}

absl::Status RunVerify(const Args& args, VerifyState& state) {
  DMASK_ASSIGN_OR_RETURN(auto cache, CacheReader::Open(state.file.cache));
  std::vector<std::string> problems;
  absl::Status status = cache->Verify(&problems);
  nlohmann::json json = {{"cache", cache->path()},
                         {"models", cache->model_count()},
                         {"masks", cache->model_count() * cache->options().grid.views()},
                         {"content_hash", cache->content_hash().ToHex()},
                         {"problems", problems}};
  std::string text;
  if (status.ok()) {
    text = absl::StrCat("cache ", cache->path(), " is intact: ", cache->model_count(), " models, ",
                        cache->model_count() * cache->options().grid.views(), " masks, content ",
                        cache->content_hash().ToHex(), "\n");
  }
  if (!state.libraries.empty()) {
    LibraryOptions options;
    DMASK_RETURN_IF_ERROR(ApplyLibrarySelection(state.selection, &options));
    std::vector<std::unique_ptr<Library>> opened;
    for (const std::string& path : state.libraries) {
      DMASK_ASSIGN_OR_RETURN(std::unique_ptr<Library> library, Library::Open(path, options));
      opened.push_back(std::move(library));
    }
    const LibraryListing listing = ListLibraries(opened, state.jobs);
    const Coverage coverage = CompareCoverage(*cache, listing);
    json["library"] = {{"libraries", state.libraries},
                       {"models", listing.entries.size()},
                       {"library_hash", listing.Identity().ToHex()},
                       {"recorded_library_hash", cache->provenance().library_hash.ToHex()},
                       {"exact", coverage.exact()},
                       {"missing", coverage.missing},
                       {"extra", coverage.extra},
                       {"stale", coverage.stale}};
    if (coverage.exact()) {
      absl::StrAppend(&text, "  it holds exactly the ", listing.entries.size(),
                      " models of the library, each from its source as it is now\n");
    } else if (status.ok()) {
      status = absl::FailedPreconditionError(absl::StrCat(
          "cache '", cache->path(), "' does not cover the library (", listing.entries.size(),
          " models): ", coverage.missing.size(), " missing, ", coverage.extra.size(), " extra, ",
          coverage.stale.size(), " stale",
          coverage.missing.empty() ? "" : absl::StrCat("; missing: ", IdsText(coverage.missing)),
          coverage.extra.empty() ? "" : absl::StrCat("; extra: ", IdsText(coverage.extra)),
          coverage.stale.empty() ? "" : absl::StrCat("; stale: ", IdsText(coverage.stale)),
          coverage.missing.empty()
              ? ""
              : " (a model precompute skipped, a broken file say, is missing too: its summary "
                "names it)"));
    }
  }
  json["ok"] = status.ok();
  if (state.file.json) {
    PrintJson(json);
  } else {
    std::cout << text;
  }
  return status;
}

absl::Status RunInfo(const Args& args, CacheFileState& state) {
  DMASK_ASSIGN_OR_RETURN(auto cache, CacheReader::Open(state.cache));
  std::map<std::string, int64_t> per_category;
  nlohmann::json models = nlohmann::json::array();
  for (int64_t i = 0; i < cache->model_count(); ++i) {
    const CachedModel& model = cache->model(i);
    ++per_category[model.category];
    if (state.models) {
      models.push_back({{"id", model.id},
                        {"category", model.category},
                        {"name", model.name},
                        {"source", model.source_path},
                        {"source_hash", model.source_hash.ToHex()},
                        {"triangles", model.stats.triangles}});
    }
  }
  nlohmann::json json = {{"cache", cache->path()},
                         {"format_bytes", cache->file_bytes()},
                         {"content_hash", cache->content_hash().ToHex()},
                         {"render_version", cache->render_version()},
                         {"options", OptionsJson(cache->options())},
                         {"models", cache->model_count()},
                         {"categories", per_category}};
  const CacheProvenance& provenance = cache->provenance();
  if (provenance.recorded()) {
    json["shard"] = absl::StrCat(provenance.shard_index, "/", provenance.shard_count);
    json["library_models"] = provenance.library_models;
    json["library_hash"] = provenance.library_hash.ToHex();
  }
  if (state.models) json["model_list"] = models;
  if (state.json) {
    PrintJson(json);
    return absl::OkStatus();
  }
  const DMaskOptions& options = cache->options();
  std::cout << "cache " << cache->path() << "\n  " << cache->model_count() << " models, "
            << options.grid.azimuth_bins << " x " << options.grid.elevation_bins << " views of "
            << options.mask_size << " x " << options.mask_size << ", distance " << options.distance
            << ", supersampling " << options.supersampling << "\n  content "
            << cache->content_hash().ToHex() << ", " << cache->file_bytes() << " bytes\n  "
            << (provenance.recorded()
                    ? absl::StrCat(provenance.shard_count == 1
                                       ? std::string("the whole library")
                                       : absl::StrCat("shard ", provenance.shard_index, "/",
                                                      provenance.shard_count, " of a library"),
                                   " of ", provenance.library_models, " models (library ",
                                   provenance.library_hash.ToHex(), ")")
                    : std::string("no shard record (written before dmask kept one)"))
            << "\n";
  for (const auto& [category, count] : per_category) {
    std::cout << "  " << category << ": " << count << "\n";
  }
  if (state.models) {
    for (const auto& model : models) {
      std::cout << "  " << model["id"].get<std::string>() << "\t"
                << model["category"].get<std::string>() << "\t" << model["triangles"].get<int64_t>()
                << " triangles\n";
    }
  }
  return absl::OkStatus();
}

absl::Status RunExport(const Args& args, CacheFileState& state) {
  DMASK_ASSIGN_OR_RETURN(auto cache, CacheReader::Open(state.cache));
  DMASK_ASSIGN_OR_RETURN(int64_t files, ExportPngs(*cache, state.out));
  if (state.json) {
    PrintJson({{"cache", cache->path()}, {"out", state.out}, {"files", files}});
  } else {
    std::cout << "wrote " << files << " PNGs under " << state.out << "\n";
  }
  return absl::OkStatus();
}

absl::Status RunMerge(const Args& args, CacheFileState& state) {
  if (args.positionals().empty()) return UsageError("merge needs SHARD files");
  DMASK_ASSIGN_OR_RETURN(Hash128 content, MergeCaches(args.positionals(), state.out));
  if (state.json) {
    PrintJson({{"out", state.out}, {"content_hash", content.ToHex()}});
  } else {
    std::cout << "merged " << args.positionals().size() << " caches into " << state.out
              << " (content " << content.ToHex() << ")\n";
  }
  return absl::OkStatus();
}

absl::Status RunSheet(const Args& args, CacheFileState& state) {
  DMASK_ASSIGN_OR_RETURN(auto cache, CacheReader::Open(state.cache));
  if (cache->model_count() == 0) return absl::NotFoundError("the cache holds no models");
  int64_t index = 0;
  if (!state.model.empty()) {
    std::optional<int64_t> found = cache->Find(state.model);
    if (!found) {
      return absl::NotFoundError(
          absl::StrCat("model '", state.model, "' is not in cache '", cache->path(), "'"));
    }
    index = *found;
  }
  const CachedModel& model = cache->model(index);
  DMASK_ASSIGN_OR_RETURN(const uint8_t* grid, cache->Grid(index));
  DMASK_RETURN_IF_ERROR(WriteImage(
      state.out,
      ContactSheet(grid, cache->options(), absl::StrCat(model.id, " (", model.category, ")"))));
  if (state.json) {
    PrintJson({{"out", state.out}, {"model", model.id}});
  } else {
    std::cout << "wrote contact sheet of " << model.id << " to " << state.out << "\n";
  }
  return absl::OkStatus();
}

}  // namespace

std::vector<NamedCommand> CacheCommands() {
  return {
      {"render",
       TakesOperands(BoundCommand<RenderState>(
           "dmask render MESH --out DIR [grid options] [--sheet PNG] [--jobs N] [--json]",
           "Renders the D-mask grid of one mesh file, used as it is (normalized, no catalog\n"
           "transform), into DIR/azimuth_{a}_Elevation{e}.png.\n",
           BindRender, RunRender))},
      {"precompute",
       TakesOperands(BoundCommand<PrecomputeState>(
           "dmask precompute [LIBRARY...] --cache FILE [--jobs N] [--shard K/N] [grid options]",
           "Renders every model of the libraries (.sh3f catalogs, Pix3D roots, folders of meshes,\n"
           "mesh files; default: the SweetHome3D catalogs in /usr/share/sweethome3d/furniture)\n"
           "into FILE, reusing models whose source is unchanged. Models that fail for their own\n"
           "reasons (a parse error, no triangles, a file that hangs the importer) are skipped\n"
           "with the reason; an interrupted run leaves FILE intact and its finished models in\n"
           "FILE.partial for the next run. Exit status 75: run it again (an import lost to the\n"
           "machine after --retries, or another precompute holds FILE).\n",
           BindPrecompute, RunPrecompute))},
      {"verify",
       BoundCommand<VerifyState>(
           "dmask verify --cache FILE [--library L ...] [--json]",
           "Checks every checksum of a cache and its content hash; exits non-zero naming the\n"
           "first damaged record. With --library, also whether the cache covers those libraries\n"
           "exactly: no model missing, none extra, none stale (rendered from a source that has\n"
           "changed since); exits non-zero naming them.\n",
           BindVerify, RunVerify)},
      {"info",
       BoundCommand<CacheFileState>(
           "dmask info --cache FILE [--models] [--json]",
           "Describes a cache: options, content hash, models per category (--models: each).\n",
           BindInfo, RunInfo)},
      {"export",
       BoundCommand<CacheFileState>(
           "dmask export --cache FILE --out DIR [--json]",
           "Writes DIR/{category}/{model_id}/azimuth_{a}_Elevation{e}.png for every model\n"
           "('/' in ids becomes '__').\n",
           BindExport, RunExport)},
      {"merge",
       TakesOperands(BoundCommand<CacheFileState>(
           "dmask merge --out FILE SHARD... [--json]",
           "Combines the shards of one library (precompute --shard K/N, every K once) into one\n"
           "cache, identical to a single run. Refuses, naming the file, a shard missing or given\n"
           "twice, shards of another N, another library (or one that changed between the\n"
           "shards' runs) or other render options.\n",
           BindMerge, RunMerge))},
      {"sheet", BoundCommand<CacheFileState>(
                    "dmask sheet --cache FILE [--model ID] --out PNG [--json]",
                    "Writes a contact sheet of one model's grid (default: the first model).\n",
                    BindSheet, RunSheet)},
  };
}

}  // namespace dmask
