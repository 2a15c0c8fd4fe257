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
#include "util/parallel.h"
#include "util/status.h"

namespace dmask {
namespace {

constexpr char kDefaultCatalogs[] = "/usr/share/sweethome3d/furniture/*.sh3f";

// The grid options' help, with DMaskOptions' defaults.
std::string GridHelp() {
  const DMaskOptions defaults;
  return absl::StrCat(
      "  --azimuth-bins N     azimuth bins (default ", defaults.grid.azimuth_bins, ")\n",
      "  --elevation-bins N   elevation bins over [0, 100) degrees (default ",
      defaults.grid.elevation_bins, ")\n", "  --size S             mask side in pixels (default ",
      defaults.mask_size, ")\n",
      "  --distance D         camera distance in bounding-sphere radii (default ",
      defaults.distance, ")\n",
      "  --supersampling N    N x N samples in each border pixel (default ", defaults.supersampling,
      ")\n");
}
const std::set<std::string> kGridOptions = {"azimuth-bins", "elevation-bins", "size", "distance",
                                            "supersampling"};

absl::StatusOr<DMaskOptions> GridOptions(const Args& args) {
  DMaskOptions options;
  DMASK_RETURN_IF_ERROR(ReadGridBins(args, &options.grid));
  DMASK_ASSIGN_OR_RETURN(options.mask_size,
                         args.GetInt("size", options.mask_size, kMinMaskSize, kMaxMaskSize));
  DMASK_ASSIGN_OR_RETURN(options.distance,
                         args.GetDouble("distance", options.distance, 1.0 + 1e-9, 1000.0));
  DMASK_ASSIGN_OR_RETURN(options.supersampling,
                         args.GetInt("supersampling", options.supersampling, 1, 16));
  if (absl::Status status = options.Check(); !status.ok()) return UsageError(status.message());
  return options;
}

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

absl::Status RunRender(const Args& args) {
  if (args.positionals().size() != 1) {
    return UsageError("render takes exactly one MESH");
  }
  DMASK_RETURN_IF_ERROR(NeedOption(args, "out"));
  DMASK_ASSIGN_OR_RETURN(DMaskOptions options, GridOptions(args));
  DMASK_ASSIGN_OR_RETURN(MeshImportOptions import, ImportOptions(args));
  DMASK_ASSIGN_OR_RETURN(int jobs, args.GetInt("jobs", HardwareThreads(), 1, 1024));
  const std::string& path = args.positionals()[0];
  DMASK_ASSIGN_OR_RETURN(ImportedMesh imported, ImportMeshFile(path, import));
  const LoadedModel model = FinishLoad(std::move(imported), Hash128{});
  std::vector<uint8_t> grid;
  RenderCounters counters;
  DMASK_RETURN_IF_ERROR(RenderDMaskGrid(model.mesh, options, jobs, &grid, &counters));
  const std::string out = args.Get("out");
  DMASK_RETURN_IF_ERROR(WriteGridPngs(grid.data(), options, out));
  if (args.Has("sheet")) {
    DMASK_RETURN_IF_ERROR(WriteImage(args.Get("sheet"), ContactSheet(grid.data(), options, path)));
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
  if (args.Has("json")) {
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

absl::Status RunPrecompute(const Args& args) {
  DMASK_RETURN_IF_ERROR(NeedOption(args, "cache"));
  PrecomputeOptions options;
  DMASK_ASSIGN_OR_RETURN(options.dmask, GridOptions(args));
  DMASK_ASSIGN_OR_RETURN(options.library.import, ImportOptions(args));
  DMASK_ASSIGN_OR_RETURN(options.jobs, args.GetInt("jobs", 0, 0, 1024));
  if (args.Has("shard")) {
    DMASK_RETURN_IF_ERROR(
        ParseShard(args.Get("shard"), &options.shard_index, &options.shard_count));
  }
  options.library.include_unmapped = args.Has("include-unmapped");
  std::optional<CategoryMap> category_map;
  if (args.Has("category-map")) {
    DMASK_ASSIGN_OR_RETURN(std::string text, ReadFile(args.Get("category-map"), 16 << 20));
    DMASK_ASSIGN_OR_RETURN(category_map, CategoryMap::Parse(text, args.Get("category-map")));
    options.library.category_map = &*category_map;
  }
  std::vector<std::string> libraries = args.positionals();
  if (libraries.empty()) {
    libraries = DefaultCatalogs();
    if (libraries.empty()) {
      return absl::NotFoundError(absl::StrCat("no LIBRARY given and no default catalogs at ",
                                              kDefaultCatalogs,
                                              " (apt-get install sweethome3d-furniture)"));
    }
  }
  DMASK_ASSIGN_OR_RETURN(PrecomputeSummary summary,
                         Precompute(libraries, args.Get("cache"), options));
  if (args.Has("json")) {
    nlohmann::json json = summary.ToJson();
    json["cache"] = args.Get("cache");
    json["libraries"] = libraries;
    PrintJson(json);
    return absl::OkStatus();
  }
  std::cout << "cache " << args.Get("cache") << ": " << summary.models << " models ("
            << summary.rendered << " rendered, " << summary.reused << " reused, "
            << summary.skipped.size() << " skipped, " << summary.left_out.size()
            << " left out by the libraries) in " << summary.seconds << " s\n";
  std::cout << "  time summed over workers: load " << summary.load_seconds << " s, bvh "
            << summary.bvh_seconds << " s, trace " << summary.trace_seconds << " s; write "
            << summary.write_seconds << " s; " << summary.rays << " rays; peak memory "
            << summary.peak_rss_bytes / (1 << 20) << " MiB (importers "
            << summary.importer_peak_rss_bytes / (1 << 20) << " MiB)\n";
  for (const std::string& warning : summary.warnings) std::cout << "  warning: " << warning << "\n";
  for (const SkippedModel& skipped : summary.skipped) {
    std::cout << "  skipped " << skipped.id << ": " << skipped.reason << "\n";
  }
  if (args.Has("list-left-out")) {
    for (const LeftOutModel& left_out : summary.left_out) {
      std::cout << "  left out " << left_out.where << ": " << left_out.reason << "\n";
    }
  }
  return absl::OkStatus();
}

absl::Status RunVerify(const Args& args) {
  DMASK_ASSIGN_OR_RETURN(auto cache, OpenCache(args));
  std::vector<std::string> problems;
  absl::Status status = cache->Verify(&problems);
  if (args.Has("json")) {
    PrintJson({{"cache", cache->path()},
               {"ok", status.ok()},
               {"models", cache->model_count()},
               {"masks", cache->model_count() * cache->options().grid.views()},
               {"content_hash", cache->content_hash().ToHex()},
               {"problems", problems}});
  } else if (status.ok()) {
    std::cout << "cache " << cache->path() << " is intact: " << cache->model_count() << " models, "
              << cache->model_count() * cache->options().grid.views() << " masks, content "
              << cache->content_hash().ToHex() << "\n";
  }
  return status;
}

absl::Status RunInfo(const Args& args) {
  DMASK_ASSIGN_OR_RETURN(auto cache, OpenCache(args));
  std::map<std::string, int64_t> per_category;
  nlohmann::json models = nlohmann::json::array();
  for (int64_t i = 0; i < cache->model_count(); ++i) {
    const CachedModel& model = cache->model(i);
    ++per_category[model.category];
    if (args.Has("models")) {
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
  if (args.Has("models")) json["model_list"] = models;
  if (args.Has("json")) {
    PrintJson(json);
    return absl::OkStatus();
  }
  const DMaskOptions& options = cache->options();
  std::cout << "cache " << cache->path() << "\n  " << cache->model_count() << " models, "
            << options.grid.azimuth_bins << " x " << options.grid.elevation_bins << " views of "
            << options.mask_size << " x " << options.mask_size << ", distance " << options.distance
            << ", supersampling " << options.supersampling << "\n  content "
            << cache->content_hash().ToHex() << ", " << cache->file_bytes() << " bytes\n";
  for (const auto& [category, count] : per_category) {
    std::cout << "  " << category << ": " << count << "\n";
  }
  if (args.Has("models")) {
    for (const auto& model : models) {
      std::cout << "  " << model["id"].get<std::string>() << "\t"
                << model["category"].get<std::string>() << "\t" << model["triangles"].get<int64_t>()
                << " triangles\n";
    }
  }
  return absl::OkStatus();
}

absl::Status RunExport(const Args& args) {
  DMASK_RETURN_IF_ERROR(NeedOption(args, "out"));
  DMASK_ASSIGN_OR_RETURN(auto cache, OpenCache(args));
  DMASK_ASSIGN_OR_RETURN(int64_t files, ExportPngs(*cache, args.Get("out")));
  if (args.Has("json")) {
    PrintJson({{"cache", cache->path()}, {"out", args.Get("out")}, {"files", files}});
  } else {
    std::cout << "wrote " << files << " PNGs under " << args.Get("out") << "\n";
  }
  return absl::OkStatus();
}

absl::Status RunMerge(const Args& args) {
  DMASK_RETURN_IF_ERROR(NeedOption(args, "out"));
  if (args.positionals().empty()) return UsageError("merge needs SHARD files");
  DMASK_ASSIGN_OR_RETURN(Hash128 content, MergeCaches(args.positionals(), args.Get("out")));
  if (args.Has("json")) {
    PrintJson({{"out", args.Get("out")}, {"content_hash", content.ToHex()}});
  } else {
    std::cout << "merged " << args.positionals().size() << " caches into " << args.Get("out")
              << " (content " << content.ToHex() << ")\n";
  }
  return absl::OkStatus();
}

absl::Status RunSheet(const Args& args) {
  DMASK_RETURN_IF_ERROR(NeedOption(args, "out"));
  DMASK_ASSIGN_OR_RETURN(auto cache, OpenCache(args));
  if (cache->model_count() == 0) return absl::NotFoundError("the cache holds no models");
  int64_t index = 0;
  if (args.Has("model")) {
    std::optional<int64_t> found = cache->Find(args.Get("model"));
    if (!found) {
      return absl::NotFoundError(
          absl::StrCat("model '", args.Get("model"), "' is not in cache '", cache->path(), "'"));
    }
    index = *found;
  }
  const CachedModel& model = cache->model(index);
  DMASK_ASSIGN_OR_RETURN(const uint8_t* grid, cache->Grid(index));
  DMASK_RETURN_IF_ERROR(WriteImage(
      args.Get("out"),
      ContactSheet(grid, cache->options(), absl::StrCat(model.id, " (", model.category, ")"))));
  if (args.Has("json")) {
    PrintJson({{"out", args.Get("out")}, {"model", model.id}});
  } else {
    std::cout << "wrote contact sheet of " << model.id << " to " << args.Get("out") << "\n";
  }
  return absl::OkStatus();
}

}  // namespace

std::vector<NamedCommand> CacheCommands() {
  return {
      {"render",
       {"dmask render MESH --out DIR [grid options] [--sheet PNG] [--jobs N] [--json]",
        "Renders the D-mask grid of one mesh file, used as it is (normalized, no catalog\n"
        "transform), into DIR/azimuth_{a}_Elevation{e}.png.\n" +
            GridHelp() +
            "  --max-triangles N    refuse meshes with more triangles (default 10000000)\n"
            "  --import-timeout S   give up on an import after S seconds (default 120)\n"
            "  --sheet PNG          also write a contact sheet\n"
            "  --jobs N             threads (default: all cores)\n",
        With(kGridOptions, {"out", "sheet", "jobs", "max-triangles", "import-timeout"}),
        {"json"},
        RunRender}},
      {"precompute",
       {"dmask precompute [LIBRARY...] --cache FILE [--jobs N] [--shard K/N] [grid options]",
        "Renders every model of the libraries (.sh3f catalogs, Pix3D roots, folders of meshes,\n"
        "mesh files; default: the SweetHome3D catalogs in /usr/share/sweethome3d/furniture)\n"
        "into FILE, reusing models whose source is unchanged. Models that fail are skipped\n"
        "with a reason; an interrupted run leaves FILE intact and its finished models in\n"
        "FILE.partial for the next run.\n" +
            GridHelp() +
            "  --jobs N             worker threads (default: all cores)\n"
            "  --shard K/N          only models whose id hashes to shard K of N (0 <= K < N)\n"
            "  --category-map TSV   replace the built-in catalog category table\n"
            "  --include-unmapped   keep catalog entries that fit no Pix3D category\n"
            "  --max-triangles N    skip meshes with more triangles (default 10000000)\n"
            "  --import-timeout S   skip a model whose import takes over S seconds (default 120)\n"
            "  --list-left-out      list entries the libraries left out, with reasons\n"
            "  --json               print the summary as JSON\n",
        With(kGridOptions,
             {"cache", "jobs", "shard", "category-map", "max-triangles", "import-timeout"}),
        {"json", "include-unmapped", "list-left-out"},
        RunPrecompute}},
      {"verify",
       {"dmask verify --cache FILE [--json]",
        "Checks every checksum of a cache and its content hash; exits non-zero naming the\n"
        "first damaged record.\n",
        {"cache"},
        {"json"},
        RunVerify}},
      {"info",
       {"dmask info --cache FILE [--models] [--json]",
        "Describes a cache: options, content hash, models per category (--models: each).\n",
        {"cache"},
        {"json", "models"},
        RunInfo}},
      {"export",
       {"dmask export --cache FILE --out DIR [--json]",
        "Writes DIR/{category}/{model_id}/azimuth_{a}_Elevation{e}.png for every model\n"
        "('/' in ids becomes '__').\n",
        {"cache", "out"},
        {"json"},
        RunExport}},
      {"merge",
       {"dmask merge --out FILE SHARD... [--json]",
        "Combines caches (the shards of one library) into one, identical to a single run.\n",
        {"out"},
        {"json"},
        RunMerge}},
      {"sheet",
       {"dmask sheet --cache FILE [--model ID] --out PNG [--json]",
        "Writes a contact sheet of one model's grid (default: the first model).\n",
        {"cache", "model", "out"},
        {"json"},
        RunSheet}},
  };
}

}  // namespace dmask
