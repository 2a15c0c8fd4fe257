// dmask: D-mask renderer, cache and tools. `dmask help` lists the commands.

#include <glob.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <string>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "cache/cache.h"
#include "cache/export.h"
#include "cache/merge.h"
#include "cache/precompute.h"
#include "dataset/camera_table.h"
#include "dataset/pix3d.h"
#include "dataset/stats.h"
#include "index/exact_retrieval.h"
#include "index/fine_rerank.h"
#include "index/mask_index.h"
#include "index/neighbour_search.h"
#include "index/query_mask.h"
#include "index/retrieval_sheet.h"
#include "midlevel/compute_features.h"
#include "midlevel/own_encoder.h"
#include "midlevel/proxy_eval.h"
#include "plot/confusion_plot.h"
#include "plot/line_plot.h"
#include "pose/evaluate.h"
#include "pose/mask_pose.h"
#include "pose/stage1.h"
#include "pose/stage2.h"
#include "renderer/image_io.h"
#include "renderer/library.h"
#include "renderer/mask.h"
#include "renderer/mesh_io.h"
#include "server/dmask_server.h"
#include "synth/dataset_sheet.h"
#include "synth/synth.h"
#include "util/args.h"
#include "util/file.h"
#include "util/parallel.h"
#include "util/progress.h"
#include "util/status.h"

namespace dmask {
namespace {

constexpr char kDefaultCatalogs[] = "/usr/share/sweethome3d/furniture/*.sh3f";

struct Command {
  std::string usage;  // first line of --help
  std::string help;   // the rest
  std::set<std::string> value_options;
  std::set<std::string> flag_options;
  std::function<absl::Status(const Args&)> run;
};

const char kGridHelp[] =
    "  --azimuth-bins N     azimuth bins (default 9)\n"
    "  --elevation-bins N   elevation bins over [0, 100) degrees (default 5)\n"
    "  --size S             mask side in pixels (default 128)\n"
    "  --distance D         camera distance in bounding-sphere radii (default 2.5)\n"
    "  --supersampling N    N x N samples in each border pixel (default 4)\n";
const std::set<std::string> kGridOptions = {"azimuth-bins", "elevation-bins", "size", "distance",
                                            "supersampling"};

std::set<std::string> With(std::set<std::string> base, std::initializer_list<std::string> more) {
  base.insert(more.begin(), more.end());
  return base;
}

// --azimuth-bins and --elevation-bins into `grid`, whose values are the defaults.
absl::Status ReadGridBins(const Args& args, GridSpec* grid) {
  DMASK_ASSIGN_OR_RETURN(grid->azimuth_bins, args.GetInt("azimuth-bins", grid->azimuth_bins, 1,
                                                         GridSpec::kMaxAzimuthBins));
  DMASK_ASSIGN_OR_RETURN(grid->elevation_bins, args.GetInt("elevation-bins", grid->elevation_bins,
                                                           1, GridSpec::kMaxElevationBins));
  return absl::OkStatus();
}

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

absl::StatusOr<MeshImportOptions> ImportOptions(const Args& args) {
  MeshImportOptions options;
  if (args.Has("max-triangles")) {
    int64_t value = 0;
    if (!absl::SimpleAtoi(args.Get("max-triangles"), &value) || value <= 0) {
      return UsageError(absl::StrCat("--max-triangles must be a positive integer, got '",
                                     args.Get("max-triangles"), "'"));
    }
    options.max_triangles = value;
  }
  DMASK_ASSIGN_OR_RETURN(options.timeout_seconds,
                         args.GetDouble("import-timeout", options.timeout_seconds, 1, 86400));
  if (absl::Status status = options.Check(); !status.ok()) return UsageError(status.message());
  return options;
}

absl::Status NeedOption(const Args& args, const std::string& name) {
  if (!args.Has(name)) return UsageError(absl::StrCat("--", name, " is required"));
  return absl::OkStatus();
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

void PrintJson(const nlohmann::json& json) { std::cout << json.dump(2) << "\n"; }

nlohmann::json OptionsJson(const DMaskOptions& options) {
  return {{"azimuth_bins", options.grid.azimuth_bins},
          {"elevation_bins", options.grid.elevation_bins},
          {"mask_size", options.mask_size},
          {"distance", options.distance},
          {"supersampling", options.supersampling}};
}

// ---- render -----------------------------------------------------------------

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

// ---- precompute ---------------------------------------------------------------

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

// ---- cache tools ----------------------------------------------------------------

absl::StatusOr<std::unique_ptr<CacheReader>> OpenCache(const Args& args) {
  DMASK_RETURN_IF_ERROR(NeedOption(args, "cache"));
  return CacheReader::Open(args.Get("cache"));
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

absl::Status RunDatasetSheet(const Args& args) {
  DMASK_RETURN_IF_ERROR(NeedOption(args, "out"));
  DMASK_ASSIGN_OR_RETURN(const int count, args.GetInt("count", 8, 1, 200));
  DMASK_ASSIGN_OR_RETURN(const int tile, args.GetInt("tile", 160, 32, 1024));
  DMASK_ASSIGN_OR_RETURN(const cv::Mat3b sheet,
                         DatasetContactSheet(args.positionals()[1], count, tile));
  DMASK_RETURN_IF_ERROR(WriteImage(args.Get("out"), sheet));
  if (args.Has("json")) {
    PrintJson({{"dataset", args.positionals()[1]}, {"out", args.Get("out")}, {"images", count}});
  } else {
    std::cout << "wrote a contact sheet of " << args.positionals()[1] << " to " << args.Get("out")
              << "\n";
  }
  return absl::OkStatus();
}

absl::Status RunDataset(const Args& args) {
  if (args.positionals().size() == 2 && args.positionals()[0] == "sheet") {
    return RunDatasetSheet(args);
  }
  if (args.positionals().size() != 2 || args.positionals()[0] != "stats") {
    return UsageError(
        "usage: dmask dataset stats FILE [--json] [--plot PNG] | dmask dataset sheet DIR --out "
        "PNG");
  }
  const std::string& path = args.positionals()[1];
  DatasetStatsOptions options;
  DMASK_RETURN_IF_ERROR(ReadGridBins(args, &options.grid));
  DMASK_ASSIGN_OR_RETURN(options.histogram_step_deg, args.GetDouble("step", 10, 1, 90));
  Pix3dFilter filter;
  if (args.Has("category")) filter.categories = args.GetAll("category");
  const absl::StatusOr<Pix3dSplit> split = ParsePix3dSplit(args.Get("split", "all"));
  if (!split.ok()) return UsageError(absl::StrCat("--", split.status().message()));
  filter.split = *split;
  filter.drop_truncated = args.Has("no-truncated");
  filter.drop_occluded = args.Has("no-occluded");
  DMASK_ASSIGN_OR_RETURN(std::vector<Pix3dSample> samples, ReadPix3dAnnotations(path));
  samples = FilterSamples(std::move(samples), filter);
  const DatasetStats stats = ComputeDatasetStats(samples, options);
  if (args.Has("plot")) {
    DMASK_RETURN_IF_ERROR(WriteImage(args.Get("plot"), PlotStats(stats, path)));
  }
  if (args.Has("cameras-out")) {
    DMASK_RETURN_IF_ERROR(
        WriteFileAtomically(args.Get("cameras-out"), CameraTableTsv(samples, path)));
  }
  if (args.Has("json")) {
    nlohmann::json json = StatsToJson(stats);
    json["file"] = path;
    PrintJson(json);
  } else {
    std::cout << path << ": " << StatsToText(stats);
  }
  return absl::OkStatus();
}

absl::Status RunSynthCommand(const Args& args) {
  SynthOptions options;
  options.libraries = args.GetAll("library");
  if (options.libraries.empty()) return UsageError("--library is required (repeatable)");
  DMASK_RETURN_IF_ERROR(NeedOption(args, "out"));
  DMASK_RETURN_IF_ERROR(NeedOption(args, "images"));
  options.out = args.Get("out");
  DMASK_ASSIGN_OR_RETURN(options.images, args.GetInt("images", 0, 1, 100'000'000));
  DMASK_ASSIGN_OR_RETURN(const int64_t seed, args.GetInt("seed", 1, 0, 2147483647));
  options.seed = static_cast<uint64_t>(seed);
  DMASK_ASSIGN_OR_RETURN(options.image_size, args.GetInt("size", 256, 32, 4096));
  absl::StatusOr<SynthDomain> domain = SynthDomain::Preset(args.Get("domain", "pix3d"));
  if (!domain.ok()) return UsageError(domain.status().message());
  options.domain = *std::move(domain);
  DMASK_ASSIGN_OR_RETURN(options.domain.max_occluders,
                         args.GetInt("max-occluders", options.domain.max_occluders, 0, 8));
  options.domain.min_occluders =
      std::min(options.domain.min_occluders, options.domain.max_occluders);
  DMASK_ASSIGN_OR_RETURN(options.domain.truncation,
                         args.GetDouble("truncation", options.domain.truncation, 0, 1));
  if (args.Has("category")) options.categories = args.GetAll("category");
  options.camera_prior = args.Get("camera-prior", "");
  options.uniform_pose = args.Has("uniform-pose");
  options.square = args.Has("square");
  DMASK_ASSIGN_OR_RETURN(options.supersampling, args.GetInt("supersampling", 2, 1, 8));
  DMASK_ASSIGN_OR_RETURN(options.test_images, args.GetDouble("test-images", 0.25, 0, 1));
  DMASK_ASSIGN_OR_RETURN(options.test_models, args.GetDouble("test-models", 0.25, 0, 1));
  DMASK_ASSIGN_OR_RETURN(options.jobs, args.GetInt("jobs", 0, 0, 1024));
  DMASK_ASSIGN_OR_RETURN(options.library.import, ImportOptions(args));
  if (absl::Status status = options.Check(); !status.ok()) return UsageError(status.message());
  DMASK_ASSIGN_OR_RETURN(const SynthSummary summary, RunSynth(options));
  if (args.Has("json")) {
    PrintJson({{"out", options.out},
               {"images", summary.images},
               {"rendered", summary.rendered},
               {"per_category", summary.per_category},
               {"models", summary.models},
               {"unusable_models", summary.unusable_models},
               {"seconds", summary.seconds}});
  } else {
    std::cout << "dataset " << options.out << ": " << summary.images << " images ("
              << summary.rendered << " rendered now, " << summary.images - summary.rendered
              << " already there) from " << summary.models << " models in "
              << absl::StrFormat("%.1f", summary.seconds) << " s\n";
    for (const auto& [category, count] : summary.per_category) {
      std::cout << "  " << category << ": " << count << "\n";
    }
    for (const std::string& reason : summary.unusable_models) {
      std::cout << "  left out: " << reason << "\n";
    }
  }
  return absl::OkStatus();
}

absl::Status RunFeatures(const Args& args) {
  DMASK_RETURN_IF_ERROR(NeedOption(args, "dataset"));
  DMASK_RETURN_IF_ERROR(NeedOption(args, "out"));
  FeatureComputeOptions options;
  for (const std::string& flag : args.GetAll("encoder")) {
    absl::StatusOr<EncoderSpec> spec = ParseEncoderFlag(flag);
    if (!spec.ok()) return UsageError(spec.status().message());
    options.encoders.push_back(*std::move(spec));
  }
  options.annotations = args.Get("annotations", "");
  DMASK_ASSIGN_OR_RETURN(const int input_size, args.GetInt("input-size", 0, 16, 1024));
  for (EncoderSpec& spec : options.encoders) spec.input_size = input_size;
  DMASK_ASSIGN_OR_RETURN(options.margin, args.GetDouble("margin", options.margin, 1, 4));
  DMASK_ASSIGN_OR_RETURN(options.batch, args.GetInt("batch", 16, 1, 1024));
  options.skip_missing = args.Has("skip-missing");
  if (absl::Status status = options.Check(); !status.ok()) return UsageError(status.message());
  DMASK_ASSIGN_OR_RETURN(const FeatureComputeSummary summary,
                         ComputeFeatures(args.Get("dataset"), options, args.Get("out")));
  if (args.Has("json")) {
    PrintJson({{"out", args.Get("out")},
               {"images", summary.images},
               {"skipped_missing", summary.skipped_missing},
               {"channels", summary.channels},
               {"seconds", summary.seconds}});
  } else {
    std::cout << "wrote " << summary.images << " feature records (" << summary.channels
              << "x16x16) to " << args.Get("out") << " in "
              << absl::StrFormat("%.1f", summary.seconds) << " s";
    if (summary.skipped_missing > 0) {
      std::cout << "; left out " << summary.skipped_missing << " samples whose files are missing";
    }
    std::cout << "\n";
  }
  return absl::OkStatus();
}

absl::Status RunTrainMidlevel(const Args& args) {
  DMASK_RETURN_IF_ERROR(NeedOption(args, "task"));
  DMASK_RETURN_IF_ERROR(NeedOption(args, "dataset"));
  DMASK_RETURN_IF_ERROR(NeedOption(args, "out"));
  MidlevelTrainingOptions options;
  options.encoder.task = args.Get("task");
  options.dataset = args.Get("dataset");
  options.annotations = args.Get("annotations", "");
  options.out = args.Get("out");
  DMASK_ASSIGN_OR_RETURN(options.encoder.input_size,
                         args.GetInt("input-size", options.encoder.input_size, 32, 512));
  DMASK_ASSIGN_OR_RETURN(options.encoder.width,
                         args.GetInt("width", options.encoder.width, 4, 256));
  DMASK_ASSIGN_OR_RETURN(options.epochs, args.GetInt("epochs", options.epochs, 1, 1000));
  DMASK_ASSIGN_OR_RETURN(options.batch, args.GetInt("batch", options.batch, 1, 1024));
  DMASK_ASSIGN_OR_RETURN(options.learning_rate,
                         args.GetDouble("learning-rate", options.learning_rate, 1e-7, 0.5));
  DMASK_ASSIGN_OR_RETURN(const int seed, args.GetInt("seed", 1, 0, 2147483647));
  options.seed = static_cast<uint64_t>(seed);
  DMASK_ASSIGN_OR_RETURN(options.threads, args.GetInt("jobs", 0, 0, 1024));
  if (absl::Status status = options.Check(); !status.ok()) return UsageError(status.message());
  DMASK_ASSIGN_OR_RETURN(const MidlevelTrainingSummary summary, TrainMidlevelEncoder(options));
  if (args.Has("json")) {
    PrintJson({{"out", options.out},
               {"task", options.encoder.task},
               {"train_images", summary.train_images},
               {"validation_images", summary.validation_images},
               {"train_loss", summary.train_loss},
               {"validation_loss", summary.validation_loss},
               {"seconds", summary.seconds}});
  } else {
    std::cout << options.encoder.task << " encoder: " << options.out << " (" << summary.train_images
              << " train, " << summary.validation_images << " validation images, "
              << absl::StrFormat("%.0f", summary.seconds) << " s)\n";
    for (size_t e = 0; e < summary.train_loss.size(); ++e) {
      std::cout << absl::StrFormat("  epoch %2d  train L1 %.4f  validation L1 %.4f\n", e + 1,
                                   summary.train_loss[e], summary.validation_loss[e]);
    }
  }
  return absl::OkStatus();
}

absl::Status RunEvalMidlevel(const Args& args) {
  DMASK_RETURN_IF_ERROR(NeedOption(args, "encoder"));
  DMASK_RETURN_IF_ERROR(NeedOption(args, "dataset"));
  ProxyEvalOptions options;
  options.encoder = args.Get("encoder");
  options.dataset = args.Get("dataset");
  options.annotations = args.Get("annotations", "");
  DMASK_ASSIGN_OR_RETURN(options.eval_size, args.GetInt("eval-size", options.eval_size, 16, 1024));
  DMASK_ASSIGN_OR_RETURN(const int limit, args.GetInt("limit", 0, 0, 100000000));
  options.limit = limit;
  DMASK_ASSIGN_OR_RETURN(options.pictures, args.GetInt("pictures", options.pictures, 0, 64));
  DMASK_ASSIGN_OR_RETURN(options.threads, args.GetInt("jobs", 0, 0, 1024));
  if (absl::Status status = options.Check(); !status.ok()) return UsageError(status.message());
  DMASK_ASSIGN_OR_RETURN(const ProxyEvalReport report, EvaluateProxyTask(options));
  if (args.Has("sheet") && !report.sheet.empty()) {
    DMASK_RETURN_IF_ERROR(WriteImage(args.Get("sheet"), report.sheet));
  }
  if (args.Has("curves")) {
    DMASK_ASSIGN_OR_RETURN(const cv::Mat3b curves, PlotTrainingCurves(options.encoder));
    DMASK_RETURN_IF_ERROR(WriteImage(args.Get("curves"), curves));
  }
  if (args.Has("json")) {
    PrintJson(ProxyEvalToJson(report));
  } else {
    std::cout << ProxyEvalToText(report);
  }
  return absl::OkStatus();
}

void PrintTrainingSummary(const Args& args, int stage, const std::string& what,
                          const std::string& out, const PoseTrainingSummary& summary) {
  if (args.Has("json")) {
    PrintJson({{"out", out},
               {"stage", stage},
               {"train_samples", summary.train_samples},
               {"validation_samples", summary.validation_samples},
               {"epochs", EpochsJson(summary.epochs)},
               {"best_epoch", summary.best_epoch},
               {"stopped_early", summary.stopped_early},
               {"resumed", summary.resumed},
               {"seconds", summary.seconds}});
    return;
  }
  std::cout << "stage " << stage << " (" << what << "): " << out << " (" << summary.train_samples
            << " train, " << summary.validation_samples << " validation samples, "
            << absl::StrFormat("%.0f", summary.seconds) << " s"
            << (summary.resumed ? ", resumed" : "") << ")\n";
  for (size_t e = 0; e < summary.epochs.size(); ++e) {
    std::cout << absl::StrFormat(
        "  epoch %2d  train loss %.4f  validation azimuth %.1f %%  elevation %.1f %%%s\n", e + 1,
        summary.epochs[e].train_loss, 100 * summary.epochs[e].validation_azimuth,
        100 * summary.epochs[e].validation_elevation,
        static_cast<int>(e + 1) == summary.best_epoch ? "  (kept)" : "");
  }
}

// --epochs, --batch, --learning-rate, --seed and --jobs of `dmask train`.
absl::Status ParseSchedule(const Args& args, PoseSchedule* schedule) {
  DMASK_ASSIGN_OR_RETURN(schedule->epochs, args.GetInt("epochs", schedule->epochs, 1, 1000));
  DMASK_ASSIGN_OR_RETURN(schedule->batch, args.GetInt("batch", schedule->batch, 2, 4096));
  DMASK_ASSIGN_OR_RETURN(schedule->learning_rate,
                         args.GetDouble("learning-rate", schedule->learning_rate, 1e-7, 0.5));
  DMASK_ASSIGN_OR_RETURN(const int seed, args.GetInt("seed", 1, 0, 2147483647));
  schedule->seed = static_cast<uint64_t>(seed);
  DMASK_ASSIGN_OR_RETURN(schedule->threads, args.GetInt("jobs", 0, 0, 1024));
  return absl::OkStatus();
}

absl::Status RunTrainStage2(const Args& args) {
  DMASK_RETURN_IF_ERROR(NeedOption(args, "cache"));
  for (const char* name : {"channels", "azimuth-bins", "elevation-bins", "fraction", "input"}) {
    if (args.Has(name)) {
      return UsageError(absl::StrCat("--", name, " is stage 1's; stage 2 takes it from there"));
    }
  }
  Stage2TrainingOptions options;
  options.dataset = args.Get("dataset");
  options.annotations = args.Get("annotations", "");
  options.features = args.Get("features");
  options.cache = args.Get("cache");
  options.model = args.Get("out");
  options.variant = args.Get("variant", options.variant);
  DMASK_ASSIGN_OR_RETURN(options.candidates, args.GetInt("candidates", options.candidates, 2, 16));
  DMASK_RETURN_IF_ERROR(ParseSchedule(args, &options.schedule));
  if (absl::Status status = options.Check(); !status.ok()) return UsageError(status.message());
  DMASK_ASSIGN_OR_RETURN(const PoseTrainingSummary summary, TrainStage2(options));
  PrintTrainingSummary(args, 2, options.variant, options.model, summary);
  return absl::OkStatus();
}

absl::Status RunTrain(const Args& args) {
  DMASK_RETURN_IF_ERROR(NeedOption(args, "stage"));
  for (const char* name : {"dataset", "out"}) DMASK_RETURN_IF_ERROR(NeedOption(args, name));
  const std::string input = args.Get("input", "features");
  if (input == "features" || args.Get("stage") == "2") {
    DMASK_RETURN_IF_ERROR(NeedOption(args, "features"));
  }
  if (args.Get("stage") == "2") return RunTrainStage2(args);
  if (args.Get("stage") != "1") {
    return UsageError(absl::StrCat("--stage must be 1 or 2, got '", args.Get("stage"), "'"));
  }
  for (const char* name : {"cache", "candidates"}) {
    if (args.Has(name)) return UsageError(absl::StrCat("--", name, " is for --stage 2"));
  }
  Stage1TrainingOptions options;
  options.dataset = args.Get("dataset");
  options.annotations = args.Get("annotations", "");
  options.features = args.Get("features", "");
  options.out = args.Get("out");
  options.net.variant = args.Get("variant", options.net.variant);
  options.net.input = input;
  DMASK_ASSIGN_OR_RETURN(
      options.net.input_channels,
      args.GetInt("channels", input == "rgb" ? 3 : options.net.input_channels, 1, 256));
  DMASK_RETURN_IF_ERROR(ReadGridBins(args, &options.net.grid));
  DMASK_ASSIGN_OR_RETURN(options.fraction, args.GetDouble("fraction", options.fraction, 1e-4, 1));
  DMASK_RETURN_IF_ERROR(ParseSchedule(args, &options.schedule));
  if (absl::Status status = options.Check(); !status.ok()) return UsageError(status.message());
  DMASK_ASSIGN_OR_RETURN(const PoseTrainingSummary summary, TrainStage1(options));
  PrintTrainingSummary(args, 1, options.net.variant, options.out, summary);
  return absl::OkStatus();
}

absl::Status RunEval(const Args& args) {
  PoseEvalOptions options;
  options.dataset = args.Get("dataset", "");
  options.annotations = args.Get("annotations", "");
  options.features = args.Get("features", "");
  options.model = args.Get("model", DMASK_MODELS_DIR "/pose");
  options.cache = args.Get("cache", "");
  options.cad = args.Get("cad", options.cad);
  options.refine = args.Has("refine");
  if (options.refine && options.cache.empty()) return UsageError("--refine needs --cache FILE");
  DMASK_ASSIGN_OR_RETURN(options.threads, args.GetInt("jobs", 0, 0, 1024));
  if (absl::Status status = options.Check(); !status.ok()) return UsageError(status.message());
  DMASK_ASSIGN_OR_RETURN(const PoseEvaluation evaluation, EvaluatePose(options));
  if (args.Has("confusion")) {
    DMASK_RETURN_IF_ERROR(MakeDirectories(args.Get("confusion")));
    ConfusionPlotOptions azimuth, elevation;
    for (int bin = 0; bin < evaluation.grid.azimuth_bins; ++bin) {
      azimuth.labels.push_back(absl::StrFormat("%.0f", evaluation.grid.AzimuthCenter(bin)));
    }
    for (int bin = 0; bin < evaluation.grid.elevation_bins; ++bin) {
      elevation.labels.push_back(absl::StrFormat("%.0f", evaluation.grid.ElevationCenter(bin)));
    }
    for (const PoseEvalSection& section : evaluation.sections) {
      azimuth.title = absl::StrCat(section.name, ": azimuth bin (centre, degrees)");
      elevation.title = absl::StrCat(section.name, ": elevation bin (centre, degrees)");
      const std::string stem = absl::StrCat(args.Get("confusion"), "/", section.name);
      DMASK_RETURN_IF_ERROR(
          WriteImage(stem + "_azimuth.png", ConfusionPlot(section.azimuth_confusion, azimuth)));
      DMASK_RETURN_IF_ERROR(WriteImage(stem + "_elevation.png",
                                       ConfusionPlot(section.elevation_confusion, elevation)));
    }
  }
  if (args.Has("json")) {
    nlohmann::json json = PoseEvaluationToJson(evaluation);
    json["model"] = options.model;
    PrintJson(json);
  } else {
    std::cout << PoseEvaluationToMarkdown(evaluation);
  }
  return absl::OkStatus();
}

absl::Status RunPlot(const Args& args) {
  for (const char* name : {"series", "out"}) DMASK_RETURN_IF_ERROR(NeedOption(args, name));
  DMASK_ASSIGN_OR_RETURN(const std::string text, ReadFile(args.Get("series"), 1 << 24));
  const nlohmann::json json = nlohmann::json::parse(text, nullptr, false);
  if (!json.is_array()) {
    return absl::InvalidArgumentError(
        absl::StrCat(args.Get("series"), ": not a JSON array of {name, x, y}"));
  }
  std::vector<LineSeries> series;
  for (const nlohmann::json& entry : json) {
    LineSeries line;
    try {
      line.name = entry.at("name").get<std::string>();
      line.x = entry.at("x").get<std::vector<double>>();
      line.y = entry.at("y").get<std::vector<double>>();
    } catch (const nlohmann::json::exception&) {
      return absl::InvalidArgumentError(absl::StrCat(args.Get("series"), ": series ", series.size(),
                                                     " needs name, x and y (numbers)"));
    }
    if (line.x.size() != line.y.size()) {
      return absl::InvalidArgumentError(absl::StrCat(args.Get("series"), ": series '", line.name,
                                                     "' has ", line.x.size(), " x and ",
                                                     line.y.size(), " y values"));
    }
    series.push_back(std::move(line));
  }
  LinePlotOptions options;
  options.title = args.Get("title", "");
  options.x_label = args.Get("x-label", "");
  options.y_label = args.Get("y-label", "");
  DMASK_RETURN_IF_ERROR(WriteImage(args.Get("out"), LinePlot(series, options)));
  if (args.Has("json")) PrintJson({{"out", args.Get("out")}, {"series", series.size()}});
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

// ---- retrieve ------------------------------------------------------------------

nlohmann::json HitsJson(const std::vector<RetrievalHit>& hits) {
  nlohmann::json json = nlohmann::json::array();
  for (const RetrievalHit& hit : hits) {
    json.push_back({{"model_id", hit.model_id},
                    {"instance", hit.instance},
                    {"category", hit.category},
                    {"azimuth_bin", hit.azimuth_bin},
                    {"elevation_bin", hit.elevation_bin},
                    {"score", hit.score}});
  }
  return json;
}

absl::StatusOr<MaskIndexOptions> IndexOptionsFromArgs(const Args& args) {
  MaskIndexOptions options;
  if (args.Has("descriptor")) {
    DMASK_ASSIGN_OR_RETURN(options.descriptor.kind, ParseDescriptorKind(args.Get("descriptor")));
  }
  DMASK_ASSIGN_OR_RETURN(options.descriptor.side,
                         args.GetInt("descriptor-side", options.descriptor.side, 2, 64));
  DMASK_ASSIGN_OR_RETURN(options.descriptor.pca_dims,
                         args.GetInt("pca", options.descriptor.pca_dims, 0, 4096));
  DMASK_ASSIGN_OR_RETURN(options.matching.match_size,
                         args.GetInt("match-size", options.matching.match_size, 8, 64));
  DMASK_ASSIGN_OR_RETURN(options.shortlist, args.GetInt("shortlist", options.shortlist, 1, 100000));
  options.search.backend = args.Get("backend", options.search.backend);
  if (absl::Status status = options.Check(); !status.ok()) return UsageError(status.message());
  return options;
}

absl::Status RunIndex(const Args& args) {
  if (args.positionals().size() != 1 || args.positionals()[0] != "build") {
    return UsageError(
        "usage: dmask index build (--cache FILE | --annotations JSON --root DIR --out FILE)");
  }
  if (args.Has("cache") == args.Has("annotations")) {
    return UsageError("give either --cache FILE or --annotations JSON");
  }
  DMASK_ASSIGN_OR_RETURN(int jobs, args.GetInt("jobs", HardwareThreads(), 1, 1024));
  DMASK_ASSIGN_OR_RETURN(const MaskIndexOptions options, IndexOptionsFromArgs(args));
  const auto start = std::chrono::steady_clock::now();
  std::string out;
  absl::StatusOr<Gallery> gallery;
  if (args.Has("cache")) {
    DMASK_ASSIGN_OR_RETURN(auto cache, OpenCache(args));
    out = args.Get("out", DefaultIndexPath(cache->path()));
    gallery = GalleryFromCache(*cache, options.matching.match_size, jobs);
  } else {
    if (!args.Has("out") || !args.Has("root")) {
      return UsageError("an index of --annotations needs --root DIR and --out FILE");
    }
    out = args.Get("out");
    GridSpec grid;
    DMASK_RETURN_IF_ERROR(ReadGridBins(args, &grid));
    gallery = GalleryFromAnnotations(args.Get("annotations"), args.Get("root"), grid,
                                     QueryMaskOptions(), options.matching.match_size, jobs);
  }
  DMASK_RETURN_IF_ERROR(gallery.status());
  const int64_t masks = gallery->size();
  const std::string source = gallery->source_path, source_hash = gallery->source.ToHex();
  DMASK_ASSIGN_OR_RETURN(auto index, MaskIndex::Create(std::move(gallery).value(), options, jobs));
  DMASK_RETURN_IF_ERROR(index->Save(out));
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (args.Has("json")) {
    PrintJson({{"source", source},
               {"index", out},
               {"masks", masks},
               {"descriptor", DescriptorKindName(options.descriptor.kind)},
               {"dims", options.descriptor.dims()},
               {"seconds", seconds},
               {"source_hash", source_hash}});
  } else {
    std::cout << "indexed " << masks << " masks of " << source << " into " << out << " in "
              << seconds << " s\n";
  }
  return absl::OkStatus();
}

// The retrieval that --cache, --index and --exact ask for (retrieve, pose).
struct Retriever {
  std::unique_ptr<CacheReader> cache;  // with --cache
  std::unique_ptr<MaskIndex> index;    // unless --exact on a cache
  Gallery cache_gallery;               // --exact on a cache without an index
  const Gallery* gallery = nullptr;
  RetrieveFunction retrieve;
};

absl::StatusOr<std::unique_ptr<Retriever>> OpenRetriever(const Args& args) {
  if (!args.Has("cache") && !args.Has("index")) {
    return UsageError("give --cache FILE (its index, or --exact) or --index FILE");
  }
  DMASK_ASSIGN_OR_RETURN(const MaskIndexOptions options, IndexOptionsFromArgs(args));
  DMASK_ASSIGN_OR_RETURN(const int jobs, args.GetInt("jobs", HardwareThreads(), 1, 1024));
  auto retriever = std::make_unique<Retriever>();
  CacheReader* cache = nullptr;
  if (args.Has("cache")) {
    DMASK_ASSIGN_OR_RETURN(retriever->cache, OpenCache(args));
    cache = retriever->cache.get();
  }
  if (args.Has("index") || !args.Has("exact")) {
    const std::string path = args.Get("index", cache ? DefaultIndexPath(cache->path()) : "");
    if (!FileExists(path)) {
      return absl::NotFoundError(absl::StrCat("no index at '", path,
                                              "': build it with dmask index build --cache ",
                                              cache ? cache->path() : "FILE", ", or use --exact"));
    }
    if (cache) {
      DMASK_ASSIGN_OR_RETURN(retriever->index, MaskIndex::LoadForCache(path, *cache, options));
    } else {
      DMASK_ASSIGN_OR_RETURN(retriever->index, MaskIndex::Load(path, options));
    }
  } else {
    DMASK_ASSIGN_OR_RETURN(retriever->cache_gallery,
                           GalleryFromCache(*cache, options.matching.match_size, jobs));
  }
  retriever->gallery = retriever->index ? &retriever->index->gallery() : &retriever->cache_gallery;
  const Retriever* self = retriever.get();
  const bool exact = args.Has("exact");
  const TemplateMatchOptions matching = options.matching;
  retriever->retrieve = [self, exact, matching,
                         jobs](const RetrievalRequest& request) -> absl::StatusOr<RetrievalResult> {
    if (exact) return RetrieveExact(*self->gallery, request, matching, jobs);
    return self->index->Retrieve(request);
  };
  return retriever;
}

// The fine rerank's views as JSON, beside the models they rank.
nlohmann::json FineViewsJson(const FineRerankResult& fine) {
  nlohmann::json json = nlohmann::json::array();
  for (size_t i = 0; i < fine.views.size(); ++i) {
    const FineView& view = fine.views[i];
    json.push_back({{"model_id", fine.models[i].model_id},
                    {"instance", fine.models[i].instance},
                    {"azimuth_deg", view.azimuth_deg},
                    {"elevation_deg", view.elevation_deg},
                    {"distance", view.distance},
                    {"iou", view.iou},
                    {"fit", view.fit}});
  }
  return json;
}

absl::Status RunRetrieve(const Args& args) {
  DMASK_ASSIGN_OR_RETURN(const std::unique_ptr<Retriever> retriever, OpenRetriever(args));
  const CacheReader* cache = retriever->cache.get();
  const Gallery& gallery = *retriever->gallery;
  const RetrieveFunction& retrieve = retriever->retrieve;
  if (args.Has("mask") == args.Has("queries")) {
    return UsageError("give either --mask PNG or --queries LIST");
  }
  RetrievalRequest request;
  DMASK_ASSIGN_OR_RETURN(request.top_k, args.GetInt("top", request.top_k, 1, 1000));
  ViewPrior prior;
  if (args.Has("view-prior")) {
    DMASK_ASSIGN_OR_RETURN(prior, ViewPrior::Read(args.Get("view-prior")));
    request.view_prior = &prior;
  }
  DMASK_ASSIGN_OR_RETURN(request.prior_weight,
                         args.GetDouble("prior-weight", request.prior_weight, 0, 100));
  QueryMaskOptions query_options;
  query_options.mask_size = cache ? cache->options().mask_size : query_options.mask_size;
  request.mask_size = query_options.mask_size;
  // --fine-cache F[,F...]: the best models reranked on finer D-masks.
  std::unique_ptr<FineReranker> fine;
  if (args.Has("fine-cache")) {
    FineRerankOptions fine_options;
    DMASK_ASSIGN_OR_RETURN(fine_options.candidates,
                           args.GetInt("fine-candidates", fine_options.candidates, 1, 100));
    DMASK_ASSIGN_OR_RETURN(
        fine,
        FineReranker::Create(
            gallery, absl::StrSplit(args.Get("fine-cache"), ',', absl::SkipEmpty()), fine_options));
  }

  // One query: its normalized mask, the retrieval, and the fine rerank.
  struct Answer {
    std::vector<uint8_t> query;
    RetrievalResult result;
    std::optional<FineRerankResult> fine;
  };
  auto answer = [&](const std::string& path,
                    const std::string& category) -> absl::StatusOr<Answer> {
    Answer out;
    DMASK_ASSIGN_OR_RETURN(const cv::Mat image, ReadMaskImage(path, query_options));
    absl::StatusOr<std::vector<uint8_t>> query = NormalizeMask(image, query_options);
    if (!query.ok()) {
      return absl::Status(query.status().code(),
                          absl::StrCat("'", path, "': ", query.status().message()));
    }
    out.query = std::move(query).value();
    RetrievalRequest asked = request;
    asked.packed_query = out.query.data();
    asked.category = category;
    if (!fine) {
      DMASK_ASSIGN_OR_RETURN(out.result, retrieve(asked));
      return out;
    }
    DMASK_ASSIGN_OR_RETURN(const MaskCut cut, CutByBorder(image, query_options));
    DMASK_ASSIGN_OR_RETURN(out.fine, fine->Retrieve(asked, cut, retrieve));
    out.result = out.fine->indexed;
    return out;
  };
  auto answer_json = [](const Answer& found) {
    nlohmann::json json = {
        {"hits", HitsJson(found.result.hits)},
        {"models", HitsJson(found.fine ? found.fine->models : found.result.per_model)}};
    if (found.fine) json["fine"] = FineViewsJson(*found.fine);
    return json;
  };

  if (args.Has("mask")) {
    const std::string category = args.Get("category");
    DMASK_ASSIGN_OR_RETURN(const Answer found, answer(args.Get("mask"), category));
    if (args.Has("sheet")) {
      DMASK_RETURN_IF_ERROR(
          WriteImage(args.Get("sheet"),
                     RetrievalSheet(found.query, request.mask_size, found.result, gallery)));
    }
    if (args.Has("json")) {
      nlohmann::json json = {{"query", args.Get("mask")}, {"category", category}};
      json.update(answer_json(found));
      PrintJson(json);
      return absl::OkStatus();
    }
    for (const RetrievalHit& hit : found.result.hits) {
      std::printf("%.4f  %s  (%s)  azimuth bin %d, elevation bin %d\n", hit.score,
                  hit.model_id.c_str(), hit.category.c_str(), hit.azimuth_bin, hit.elevation_bin);
    }
    if (found.fine) {
      std::printf("reranked on finer views (IoU + prior):\n");
      for (size_t i = 0; i < found.fine->views.size(); ++i) {
        const FineView& view = found.fine->views[i];
        std::printf("%.4f  %s  azimuth %.1f, elevation %.1f, distance %.1f (IoU %.4f)\n", view.fit,
                    found.fine->models[i].model_id.c_str(), view.azimuth_deg, view.elevation_deg,
                    view.distance, view.iou);
      }
    }
    return absl::OkStatus();
  }

  // Batch: one JSON object per line, in input order; a bad line gets an error
  // object and the rest go on.
  std::ifstream list(args.Get("queries"));
  if (!list) {
    return absl::NotFoundError(absl::StrCat("cannot read query list '", args.Get("queries"), "'"));
  }
  std::string line;
  int failed = 0;
  while (std::getline(list, line)) {
    const absl::string_view trimmed = absl::StripAsciiWhitespace(line);
    if (trimmed.empty() || trimmed[0] == '#') continue;
    // "PNG [CATEGORY]"; the path may hold spaces: the category is the last
    // word unless the whole line names a file.
    std::string path(trimmed), category;
    const size_t last_space = trimmed.find_last_of(" \t");
    if (last_space != absl::string_view::npos && !FileExists(path)) {
      path = std::string(absl::StripTrailingAsciiWhitespace(trimmed.substr(0, last_space)));
      category = std::string(trimmed.substr(last_space + 1));
    }
    nlohmann::json json = {{"query", path}, {"category", category}};
    const absl::StatusOr<Answer> found = answer(path, category);
    if (found.ok()) {
      json.update(answer_json(*found));
    } else {
      json["error"] = std::string(found.status().message());
      ++failed;
    }
    std::cout << json.dump() << "\n" << std::flush;
  }
  if (failed > 0) {
    return absl::UnknownError(absl::StrCat(failed, " queries failed (see their \"error\")"));
  }
  return absl::OkStatus();
}

// ---- pose (from a mask alone) ----------------------------------------------

nlohmann::json MaskPoseJson(const MaskPoseAnswer& answer) {
  nlohmann::json json = {{"cad_id", answer.cad_id},
                         {"instance", answer.instance},
                         {"category", answer.category},
                         {"cad_retrieved", answer.cad_retrieved},
                         {"score", answer.score},
                         {"azimuth_bin", answer.azimuth_bin},
                         {"elevation_bin", answer.elevation_bin},
                         {"azimuth_deg", answer.azimuth_deg},
                         {"elevation_deg", answer.elevation_deg},
                         {"dmask_view", answer.dmask_view}};
  if (answer.refined) {
    json["refined"] = {{"azimuth_deg", answer.refined_pose.angles.azimuth_deg},
                       {"elevation_deg", answer.refined_pose.angles.elevation_deg},
                       {"inplane_deg", answer.refined_pose.angles.inplane_deg},
                       {"distance_radii", answer.refined_pose.distance},
                       {"iou", answer.refined_pose.iou},
                       {"fit", answer.fit},
                       {"renders", answer.refined_pose.renders}};
  }
  if (!answer.ranked.empty()) {
    nlohmann::json ranked = nlohmann::json::array();
    for (const MaskPoseAnswer::Candidate& candidate : answer.ranked) {
      ranked.push_back({{"cad_id", candidate.cad_id},
                        {"instance", candidate.instance},
                        {"iou", candidate.iou},
                        {"fit", candidate.fit}});
    }
    json["ranked"] = ranked;
  }
  return json;
}

std::string MaskPoseText(const MaskPoseAnswer& answer) {
  std::string text = absl::StrFormat(
      "%s (%s, %s, score %.4f): azimuth bin %d (%.0f deg), elevation bin %d (%.0f deg)",
      answer.cad_id, answer.category, answer.cad_retrieved ? "retrieved" : "given", answer.score,
      answer.azimuth_bin, answer.azimuth_deg, answer.elevation_bin, answer.elevation_deg);
  if (answer.refined) {
    absl::StrAppendFormat(
        &text, "; refined azimuth %.1f, elevation %.1f, in-plane %.1f deg (IoU %.3f)",
        answer.refined_pose.angles.azimuth_deg, answer.refined_pose.angles.elevation_deg,
        answer.refined_pose.angles.inplane_deg, answer.refined_pose.iou);
  }
  return text;
}

absl::Status RunPose(const Args& args) {
  DMASK_RETURN_IF_ERROR(NeedOption(args, "cache"));
  if (args.Has("mask") == args.Has("queries")) {
    return UsageError("give either --mask PNG or --queries LIST");
  }
  // Retrieval (and its index) only when a query has no CAD model.
  bool retrieves = args.Has("mask") && !args.Has("cad");
  std::unique_ptr<Retriever> retriever;
  auto open_retrieval = [&]() -> absl::Status {
    if (retrieves) {
      DMASK_ASSIGN_OR_RETURN(retriever, OpenRetriever(args));
    } else {
      retriever = std::make_unique<Retriever>();
      DMASK_ASSIGN_OR_RETURN(retriever->cache, OpenCache(args));
      retriever->retrieve = [](const RetrievalRequest&) -> absl::StatusOr<RetrievalResult> {
        return absl::InternalError("no retrieval was opened");
      };
    }
    return absl::OkStatus();
  };
  MaskPoseOptions options;
  DMASK_ASSIGN_OR_RETURN(options.threads, args.GetInt("jobs", HardwareThreads(), 1, 1024));
  DMASK_ASSIGN_OR_RETURN(options.candidates, args.GetInt("candidates", options.candidates, 1,
                                                         MaskPoseOptions::kMaxCandidates));
  DMASK_ASSIGN_OR_RETURN(options.prior_weight,
                         args.GetDouble("prior-weight", options.prior_weight, 0, 100));
  ViewPrior prior;
  if (args.Has("view-prior")) {
    DMASK_ASSIGN_OR_RETURN(prior, ViewPrior::Read(args.Get("view-prior")));
  }
  DMASK_ASSIGN_OR_RETURN(const std::unique_ptr<MaskPoseEstimator> estimator,
                         MaskPoseEstimator::Create(options, std::move(prior)));
  const QueryMaskOptions mask_options;

  if (args.Has("mask")) {
    DMASK_RETURN_IF_ERROR(open_retrieval());
    const CacheReader& cache = *retriever->cache;
    MaskPoseQuery query;
    DMASK_ASSIGN_OR_RETURN(query.mask, ReadMaskImage(args.Get("mask"), mask_options));
    query.category = args.Get("category");
    query.cad_id = args.Get("cad");
    query.refine = args.Has("refine");
    absl::StatusOr<std::vector<MaskPoseAnswer>> answers =
        estimator->Estimate({query}, cache, retriever->retrieve);
    if (!answers.ok()) {
      return absl::Status(answers.status().code(),
                          absl::StrCat("'", args.Get("mask"), "': ", answers.status().message()));
    }
    if (args.Has("json")) {
      nlohmann::json json = MaskPoseJson(answers->front());
      json["query"] = args.Get("mask");
      PrintJson(json);
    } else {
      std::cout << MaskPoseText(answers->front()) << "\n";
    }
    return absl::OkStatus();
  }

  // Batch: lines 'PNG [CATEGORY [CAD_ID]]', tab-separated when the line holds
  // a tab (paths with spaces), else separated by spaces; one JSON object per
  // line out, in input order; a bad line gets an error object and the rest go on.
  std::ifstream list(args.Get("queries"));
  if (!list) {
    return absl::NotFoundError(absl::StrCat("cannot read query list '", args.Get("queries"), "'"));
  }
  struct Line {
    std::string path;
    MaskPoseQuery query;
    absl::Status status;
    MaskPoseAnswer answer;
  };
  std::vector<Line> lines;
  std::string text;
  while (std::getline(list, text)) {
    const absl::string_view trimmed = absl::StripAsciiWhitespace(text);
    if (trimmed.empty() || trimmed[0] == '#') continue;
    const char separator = trimmed.find('\t') != absl::string_view::npos ? '\t' : ' ';
    const std::vector<std::string> fields =
        absl::StrSplit(trimmed, separator, absl::SkipWhitespace());
    Line line;
    line.path = fields[0];
    if (fields.size() > 3) {
      line.status = absl::InvalidArgumentError("more than 3 fields (PNG [CATEGORY [CAD_ID]])");
    }
    line.query.category = fields.size() > 1 ? fields[1] : args.Get("category");
    line.query.cad_id = fields.size() > 2 ? fields[2] : args.Get("cad");
    line.query.refine = args.Has("refine");
    retrieves = retrieves || line.query.cad_id.empty();
    lines.push_back(std::move(line));
  }
  DMASK_RETURN_IF_ERROR(open_retrieval());
  const CacheReader& cache = *retriever->cache;
  std::optional<ProgressBar> progress(std::in_place, "pose", static_cast<int64_t>(lines.size()));
  ParallelFor(static_cast<int64_t>(lines.size()), options.threads, [&](int64_t index, int) {
    Line& line = lines[static_cast<size_t>(index)];
    if (line.status.ok()) {
      absl::StatusOr<cv::Mat> mask = ReadMaskImage(line.path, mask_options);
      if (mask.ok()) {
        line.query.mask = std::move(mask).value();
        absl::StatusOr<std::vector<MaskPoseAnswer>> answers =
            estimator->Estimate({line.query}, cache, retriever->retrieve);
        if (answers.ok()) {
          line.answer = answers->front();
        } else {
          line.status = answers.status();
        }
      } else {
        line.status = mask.status();
      }
      line.query.mask.release();
    }
    progress->Advance();
  });
  progress.reset();
  int failed = 0;
  for (const Line& line : lines) {
    nlohmann::json json;
    if (line.status.ok()) {
      json = MaskPoseJson(line.answer);
    } else {
      json["error"] = std::string(line.status.message());
      ++failed;
    }
    json["query"] = line.path;
    std::cout << json.dump() << "\n";
  }
  std::cout << std::flush;
  if (failed > 0) {
    return absl::UnknownError(absl::StrCat(failed, " queries failed (see their \"error\")"));
  }
  return absl::OkStatus();
}

constexpr char kIndexHelp[] =
    "  --descriptor D       distance (default) or area, on D x D cells (--descriptor-side 16)\n"
    "  --pca N              keep N principal components (default 32; 0 keeps all)\n"
    "  --match-size R       masks are matched at R x R (default 64, at most 64)\n"
    "  --jobs N             threads (default: all cores)\n";

// ---- serve ---------------------------------------------------------------------

absl::Status RunServe(const Args& args) {
  ServerOptions options;
  options.cache_path = args.Get("cache");
  options.index_path = args.Get("index");
  options.listen = args.Get("listen", options.listen);
  options.token_file = args.Get("token-file");
  options.tls_cert_file = args.Get("tls-cert");
  options.tls_key_file = args.Get("tls-key");
  options.client_ca_file = args.Get("client-ca");
  options.insecure = args.Has("insecure");
  options.enable_render = !args.Has("no-render");
  options.metrics_listen = args.Get("metrics-listen");
  options.model_dir = args.Get("model", "");
  options.view_prior_file = args.Get("view-prior", "");
  options.fine_cache_paths = absl::StrSplit(args.Get("fine-cache"), ',', absl::SkipEmpty());
  DMASK_ASSIGN_OR_RETURN(options.max_pose_batch,
                         args.GetInt("max-pose-batch", options.max_pose_batch, 1, 4096));
  if (args.Has("library-root")) {
    options.library_roots = absl::StrSplit(args.Get("library-root"), ',', absl::SkipEmpty());
  }
  const std::string log_level = args.Get("log-level", "info");
  if (log_level != "info" && log_level != "debug") {
    return UsageError(absl::StrCat("--log-level must be info or debug, got '", log_level, "'"));
  }
  options.log_requests = log_level == "debug";
  DMASK_ASSIGN_OR_RETURN(options.worker_threads, args.GetInt("jobs", HardwareThreads(), 1, 1024));
  DMASK_ASSIGN_OR_RETURN(const int max_message_mib, args.GetInt("max-message-mib", 64, 1, 2047));
  options.max_message_bytes = max_message_mib << 20;
  DMASK_ASSIGN_OR_RETURN(const double grace, args.GetDouble("grace", 10, 0, 3600));
  if (absl::Status status = options.Check(); !status.ok()) return UsageError(status.message());
  // Signals go to the loop below, not to whichever thread gRPC runs.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGHUP);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  DMASK_ASSIGN_OR_RETURN(auto server, DMaskServer::Start(options));
  const std::string host = options.listen.substr(0, options.listen.rfind(':'));
  if (args.Has("json")) {
    std::cout << nlohmann::json({{"listening", absl::StrCat(host, ":", server->port())},
                                 {"port", server->port()},
                                 {"metrics_port", server->metrics_port()}})
                     .dump()
              << std::endl;
  } else {
    std::cout << "listening on " << host << ":" << server->port() << std::endl;
  }
  for (;;) {
    int signal = 0;
    sigwait(&signals, &signal);
    if (signal == SIGHUP) {
      const absl::Status reloaded = server->Reload();
      std::cerr << "dmask serve: "
                << (reloaded.ok() ? std::string("reloaded the cache and index")
                                  : absl::StrCat("reload failed, still serving the old cache: ",
                                                 reloaded.message()))
                << std::endl;
      continue;
    }
    std::cerr << "dmask serve: draining (up to " << grace << " s)" << std::endl;
    server->Shutdown(grace);
    server->Wait();
    return absl::OkStatus();
  }
}

const std::map<std::string, Command>& Commands() {
  static const auto* const kCommands = new std::map<std::string, Command>{
      {"render",
       {"dmask render MESH --out DIR [grid options] [--sheet PNG] [--jobs N] [--json]",
        "Renders the D-mask grid of one mesh file, used as it is (normalized, no catalog\n"
        "transform), into DIR/azimuth_{a}_Elevation{e}.png.\n" +
            std::string(kGridHelp) +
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
            std::string(kGridHelp) +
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
      {"index",
       {"dmask index build (--cache FILE | --annotations JSON --root DIR --out FILE) [--json]",
        "Builds a retrieval index (default FILE.index for a cache): the gallery's masks at\n"
        "R x R, a descriptor of each for the shortlist, and the identity of the source.\n"
        "  --cache FILE         gallery: every view of every model of the cache\n"
        "  --annotations JSON   gallery: the object masks of a pix3d.json or Mesh R-CNN split,\n"
        "                       read under --root DIR, binned by their annotated poses\n"
        "                       (--azimuth-bins 9, --elevation-bins 5)\n" +
            std::string(kIndexHelp),
        {"cache", "annotations", "root", "out", "jobs", "azimuth-bins", "elevation-bins",
         "descriptor", "descriptor-side", "pca", "match-size", "shortlist", "backend"},
        {"json"},
        RunIndex}},
      {"retrieve",
       {"dmask retrieve (--cache FILE | --index FILE) (--mask PNG | --queries LIST) [--exact] "
        "[--category C] [--top 5] [--json]",
        "Finds the CAD models (and views) whose masks best explain an object mask: the mask\n"
        "is normalized like a D-mask (tight crop, centred square, area resampling; grey >= 128\n"
        "is the object), then scored against gallery masks of the category by multi-scale\n"
        "template matching (normalized cross-correlation at the best scale and shift, in\n"
        "[0, 1], 1 = identical masks; comparable across queries).\n"
        "  --exact              brute-force template matching over every gallery mask, the\n"
        "                       paper's method; without it, the index gives a shortlist that\n"
        "                       template matching reranks\n"
        "  --index FILE         the index to use (default: FILE.index of --cache)\n"
        "  --mask PNG           one query\n"
        "  --queries LIST       lines 'PNG [CATEGORY]' (the path may hold spaces); one JSON\n"
        "                       object per line out, in order\n"
        "  --category C         only models of this category\n"
        "  --top K              hits to return (default 5); 'models' holds each model's best view\n"
        "  --shortlist N        candidates reranked (default 16)\n"
        "  --backend B          shortlist search: auto (default: exact up to " +
            std::to_string(NeighbourSearchOptions().auto_exact_limit) +
            " masks per\n"
            "                       category, flann-kdtree above), flann-linear, flann-kdtree,\n"
            "                       faiss-hnsw, faiss-flat\n"
            "  --view-prior TSV     order views that match alike by how often the category is\n"
            "                       photographed from them (a camera table: dmask dataset stats\n"
            "                       --cameras-out; see dmask pose --view-prior)\n"
            "  --prior-weight W     the prior's weight against the matching score (default " +
            absl::StrCat(RetrievalRequest().prior_weight) +
            ")\n"
            "  --fine-cache F[,F]   rerank the best models on finer D-masks of the same models\n"
            "                       (e.g. dmask precompute --azimuth-bins 72 --elevation-bins 20\n"
            "                       --size 64, one cache per camera distance, the usual one\n"
            "                       first; see docs/retrieval.md); 'models' then comes in that\n"
            "                       order\n"
            "  --fine-candidates N  the index's best models reranked (default " +
            std::to_string(FineRerankOptions().candidates) +
            "; as many are\n"
            "                       retrieved when --top is smaller, and --top returned)\n"
            "  --sheet PNG          a picture of the query beside its top hits (with --mask)\n"
            "  --jobs N             threads (default: all cores)\n",
        {"cache", "mask", "queries", "category", "top", "sheet", "jobs", "index", "shortlist",
         "backend", "view-prior", "prior-weight", "fine-cache", "fine-candidates"},
        {"exact", "json"},
        RunRetrieve}},
      {"pose",
       {"dmask pose --cache FILE (--mask PNG | --queries LIST) [--category C] [--cad ID] "
        "[--refine [--view-prior TSV]] [--exact] [--json]",
        "Pose from an object mask alone (no photograph, no pose model): the CAD model (--cad,\n"
        "or retrieved for the mask as dmask retrieve does), the D-mask view of it that best\n"
        "matches the mask, and with --refine render-and-compare refinement from that view (and\n"
        "from the best views of three other sides: silhouettes confuse front and back) to\n"
        "continuous azimuth, elevation, in-plane angle and camera distance; a mask cut by the\n"
        "image border is compared with renders cut the same way (the CAD mesh must still be\n"
        "where the cache found it). A retrieved model is refined with the runners-up: the model\n"
        "that fits best is the answer. For real masks, a cache on a finer grid retrieves better\n"
        "(docs/pose.md). For poses from a photograph, see dmask serve --model.\n"
        "  --mask PNG           one query (grey >= 128 is the object; any size)\n"
        "  --queries LIST       lines 'PNG [CATEGORY [CAD_ID]]' (tab-separated when a path holds\n"
        "                       spaces); one JSON object per line out, in order\n"
        "  --category C         retrieve among this category's models\n"
        "  --cad ID             this CAD model of the cache, no retrieval\n"
        "  --refine             also the continuous angles\n"
        "  --candidates N       with --refine, the retrieved models refined (default 3)\n"
        "  --view-prior TSV     with --refine, how often each view of a category is photographed\n"
        "                       (a camera table: dmask dataset stats --cameras-out): it chooses\n"
        "                       between poses a mask cannot tell apart (a symmetric model's\n"
        "                       ends). Build it from annotations other than those you judge on\n"
        "  --prior-weight W     the prior's weight against the IoU (default " +
            absl::StrCat(MaskPoseOptions().prior_weight) +
            ")\n"
            "  --exact              retrieval by template matching over every mask (no index)\n"
            "  --index FILE         the index to use (default: FILE.index of --cache)\n"
            "  --jobs N             threads (default: all cores)\n",
        {"cache", "mask", "queries", "category", "cad", "jobs", "index", "shortlist", "backend",
         "candidates", "view-prior", "prior-weight"},
        {"exact", "json", "refine"},
        RunPose}},
      {"serve",
       {"dmask serve --cache FILE [--index FILE] [--listen 127.0.0.1:50051] [--json]",
        "Serves dmask.v1.DMaskService over gRPC (plus grpc.health.v1 and reflection) from the\n"
        "cache and its index (default FILE.index when it exists; without one, Retrieve needs\n"
        "exact). Prints the address it listens on. SIGHUP reloads the cache and index with no\n"
        "failed call; SIGTERM or SIGINT stops taking calls, lets those in flight finish, exits 0.\n"
        "  --listen HOST:PORT   default 127.0.0.1:50051; port 0 picks a free one\n"
        "  --token-file F       require 'authorization: Bearer <token>' (the file's content)\n"
        "  --tls-cert F --tls-key F   serve TLS with this PEM certificate and key\n"
        "  --client-ca F        require client certificates signed by this PEM CA (mTLS)\n"
        "  --insecure           allow a non-loopback address without TLS or a token\n"
        "  --no-render          switch RenderDMasks (mesh uploads) off\n"
        "  --library-root D,... Precompute may read libraries under these folders (default: none,\n"
        "                       Precompute switched off)\n"
        "  --metrics-listen HOST:PORT  Prometheus metrics over HTTP at /metrics (default off)\n"
        "  --model DIR          a pose model folder (stage 1 + stage 2 and their encoders):\n"
        "                       EstimatePose and EstimatePoses (default: off)\n"
        "  --max-pose-batch N   queries per EstimatePoses call (default 64)\n"
        "  --view-prior TSV     a camera table for EstimatePose from the mask alone and for\n"
        "                       Retrieve (see dmask pose and dmask retrieve --view-prior;\n"
        "                       default: none)\n"
        "  --fine-cache F[,F]   Retrieve reranks its best models on these finer D-masks (see\n"
        "                       dmask retrieve --fine-cache; default: none)\n"
        "  --log-level L        info (default: start, reloads, drain) or debug (also one JSON\n"
        "                       line per call on stderr: method, code, ms, peer, error)\n"
        "  --max-message-mib N  largest request or reply (default 64)\n"
        "  --grace S            seconds to let calls finish on SIGTERM (default 10)\n"
        "  --jobs N             threads for exact retrieval (default: all cores)\n",
        {"cache", "index", "listen", "token-file", "tls-cert", "tls-key", "client-ca",
         "metrics-listen", "max-message-mib", "grace", "jobs", "model", "max-pose-batch",
         "view-prior", "fine-cache"},
        {"insecure", "no-render", "json"},
        RunServe}},
      {"dataset",
       {"dmask dataset (stats FILE [--json] [--plot PNG] [--cameras-out TSV] | sheet DIR --out "
        "PNG)",
        "Statistics of a pose dataset's annotations (a pix3d.json or a Mesh R-CNN split):\n"
        "samples per category, truncation and occlusion flags, azimuth / elevation / in-plane\n"
        "histograms (angles by the geometry spec's formulas) and the spec's bins.\n"
        "  --plot PNG           also draw the histograms\n"
        "  --step DEG           histogram step (default 10)\n"
        "  --azimuth-bins N --elevation-bins N   the spec's bins (default 9 and 5)\n"
        "  --category C         only this category (repeatable)\n"
        "  --no-truncated --no-occluded   drop flagged samples\n"
        "  --split S            all (default), or the samples whose image number is even or odd\n"
        "                       (the real-data protocol: choose on even, report on odd)\n"
        "  --cameras-out TSV    write the camera table that `dmask synth --camera-prior` and\n"
        "                       `dmask pose --view-prior` read (azimuth, elevation, in-plane,\n"
        "                       field of view, box fill, aspect)\n"
        "dmask dataset sheet DIR --out PNG: a contact sheet of a synthetic dataset (photo,\n"
        "masks, normals, re-shading, depth per row)\n"
        "  --count N            rows, spread over the dataset (default 8)\n"
        "  --tile S             tile side in pixels (default 160)\n",
        {"plot", "step", "azimuth-bins", "elevation-bins", "category", "split", "cameras-out",
         "out", "count", "tile"},
        {"json", "no-truncated", "no-occluded"},
        RunDataset}},
      {"features",
       {"dmask features --dataset DIR --encoder TASK=PATH [--encoder TASK=PATH ...] --out FILE",
        "Computes the frozen mid-level features of every image of a dataset (a Pix3D root)\n"
        "once: each image cropped square around its object's box, resized, RGB in [-1, 1], run\n"
        "through each encoder (TorchScript or dmask's own; float N x 8 x 16 x 16, checked at\n"
        "load); the\n"
        "encoders' channels are concatenated in the order given (normal, reshading: the\n"
        "paper's 16 x 16 x 16). One checksummed, random-access file (docs/midlevel.md).\n"
        "  --annotations FILE   a split file instead of DIR/pix3d.json\n"
        "  --input-size S       the encoders' input side (default: each encoder's own: an own\n"
        "                       encoder's config, 256 for TorchScript modules)\n"
        "  --margin M           crop side over the box's larger side (default " +
            absl::StrCat(FeatureComputeOptions().margin) +
            ")\n"
            "  --batch N            crops per encoder call (default 16)\n"
            "  --skip-missing       leave out (and count) the samples whose image, mask or model\n"
            "                       file is missing, instead of failing\n",
        {"dataset", "encoder", "out", "annotations", "input-size", "margin", "batch"},
        {"json", "skip-missing"},
        RunFeatures}},
      {"eval-midlevel",
       {"dmask eval-midlevel --encoder PATH --dataset DIR [--sheet PNG] [--curves PNG] [--json]",
        "Measures one of dmask's own encoders (with the decoder trained beside it) on its proxy\n"
        "task on a dataset it was not trained on: L1 over the crop and over the object; for\n"
        "normals the angular error (mean, median, share under 11.25 / 22.5 / 30 degrees).\n"
        "Predictions are resized to --eval-size and compared with targets cropped at that size,\n"
        "so encoders of any input size compare alike (docs/midlevel.md).\n"
        "  --annotations FILE   a split file instead of DIR/pix3d.json\n"
        "  --eval-size E        comparison side (default 128)\n"
        "  --limit N            the first N images only\n"
        "  --sheet PNG          input | prediction | target for --pictures images (default 6)\n"
        "  --curves PNG         the training's loss curves (from PATH.json)\n"
        "  --jobs N             threads (default: all cores)\n",
        {"encoder", "dataset", "annotations", "eval-size", "limit", "sheet", "pictures", "curves",
         "jobs"},
        {"json"},
        RunEvalMidlevel}},
      {"train",
       {"dmask train --stage 1|2 --dataset DIR --features FILE --out DIR [--cache FILE] [--json]",
        "Trains a stage of the paper's pose model on a dataset's frozen mid-level features\n"
        "(dmask features; normal + reshading: 16 channels), one model for every category.\n"
        "Stage 1: azimuth and elevation bins by cross-entropy. Stage 2 (after stage 1, into\n"
        "the same DIR): whether a candidate D-mask (stage 1's top azimuth bins at its elevation\n"
        "bin, from --cache, the D-masks of the dataset's CAD models) shows the pose, by binary\n"
        "cross-entropy. Adam, step decay (x0.1 every 3 epochs), early stopping on a seeded 10 %\n"
        "validation part (patience 3); keeps the best epoch in DIR/stageN.pt with\n"
        "DIR/stageN.json. Checkpoints every epoch: rerun the same command to resume.\n"
        "Deterministic for a seed and --jobs.\n"
        "  --annotations FILE   a split file instead of DIR/pix3d.json (the training split)\n"
        "  --cache FILE         stage 2: the D-mask cache of the dataset (dmask precompute DIR)\n"
        "  --candidates K       stage 2: stage 1's top azimuth bins it weighs (default 3)\n"
        "  --variant V          compact (default; for 2 CPU cores) or paper (the paper's\n"
        "                       16 x 63 x 63 -> 512 layer, ~33 M weights)\n"
        "  --channels C         feature channels (default 16)\n"
        "  --input rgb          stage 1 on the RGB crops (64 x 64) through an encoder trained\n"
        "                       with it from scratch, no --features: the paper's Baseline\n"
        "  --azimuth-bins N --elevation-bins N   (defaults 9, 5)\n"
        "  --epochs N --batch N --learning-rate LR --seed S   (defaults 10, 20, 0.001, 1)\n"
        "  --fraction F         train on this seeded share of the training samples (low data)\n"
        "  --jobs N             threads (default: all cores)\n",
        {"stage", "dataset", "annotations", "features", "out", "variant", "channels",
         "azimuth-bins", "elevation-bins", "epochs", "batch", "learning-rate", "fraction", "seed",
         "jobs", "cache", "candidates", "input"},
        {"json"},
        RunTrain}},
      {"eval",
       {"dmask eval --dataset DIR --features FILE [--model DIR] [--cache FILE] [--json]",
        "Scores a trained pose model on a dataset (its test split via --annotations): per\n"
        "category azimuth accuracy by the spec's overlap rule, elevation accuracy, top-2, and\n"
        "the means over categories, as Markdown (or JSON), one section per method: stage1;\n"
        "with --cache (the D-masks of the dataset's CAD models) also retrieval (the view of\n"
        "the best-matching D-mask) and, when DIR holds a stage 2, two_stage (default rule),\n"
        "two_stage_accepted and two_stage_soft. Every section also gives continuous errors\n"
        "(median azimuth and rotation error, share under 30°; bins answer their centres).\n"
        "  --annotations FILE   a split file instead of DIR/pix3d.json (the test split)\n"
        "  --model DIR          the model folder (default: the shipped models/pose)\n"
        "  --cad C              the CAD model stage 2 sees: retrieved (default: the index's\n"
        "                       best model of the sample's category for its mask) or annotated\n"
        "  --confusion DIR      confusion matrices as pictures: DIR/SECTION_azimuth.png, ...\n"
        "  --refine             add two_stage_refined: two_stage's answer refined by render\n"
        "                       and compare with the CAD model's mesh (its source, as the\n"
        "                       cache names it, must be readable)\n"
        "  --jobs N             threads (default: all cores)\n",
        {"dataset", "annotations", "features", "model", "cache", "cad", "confusion", "jobs"},
        {"json", "refine"},
        RunEval}},
      {"train-midlevel",
       {"dmask train-midlevel --task T --dataset DIR --out PATH [--epochs N]",
        "Trains one of dmask's own mid-level encoders on a synthetic dataset's proxy targets\n"
        "(no pose labels): an encoder RGB crop -> 8 x 16 x 16 with a decoder to the task's\n"
        "image, L1 loss, Adam; keeps the encoder of the epoch with the lowest validation loss\n"
        "(a seeded 10 % of the images). Tasks: normal, reshading, depth, edges (occlusion),\n"
        "autoencoding. Writes PATH and PATH.decoder (libtorch archives) and PATH.json (config\n"
        "and loss curves); `dmask features --encoder TASK=PATH` loads it, `dmask\n"
        "eval-midlevel` measures it. Deterministic for a seed and --jobs (docs/midlevel.md).\n"
        "  --annotations FILE   a split file instead of DIR/pix3d.json\n"
        "  --input-size S       crop side, a power of two (default 64)\n"
        "  --width W            first layer's channels, doubled at each stride (default 32)\n"
        "  --epochs N --batch N --learning-rate LR --seed S   (defaults 10, 16, 0.001, 1)\n"
        "  --jobs N             threads (default: all cores)\n",
        {"task", "dataset", "annotations", "out", "input-size", "width", "epochs", "batch",
         "learning-rate", "seed", "jobs"},
        {"json"},
        RunTrainMidlevel}},
      {"synth",
       {"dmask synth --library L [--library L ...] --out DIR --images N [--seed S] [--json]",
        "Renders a Pix3D-style dataset: photographs of one target model of a Pix3D category\n"
        "in a simple room with other furniture, lights and shadows, from cameras drawn from\n"
        "real Pix3D cameras, with visible / amodal / predicted masks, normals, re-shading,\n"
        "depth, pix3d.json and Mesh R-CNN splits by image (s1) and by model (s2); see\n"
        "docs/datasets.md. The same seed and options give the same dataset for any --jobs;\n"
        "rerun the same command after an interruption to finish it (or with more --images\n"
        "to extend it).\n"
        "  --library L          .sh3f catalog, Pix3D root or mesh folder (repeatable)\n"
        "  --size S             larger image side in pixels (default 256); the aspect ratio\n"
        "                       comes with the camera, from real Pix3D images\n"
        "  --square             square images (S x S) instead\n"
        "  --domain D           pix3d (default) or active-vision: a second look (darker,\n"
        "                       harsher light, lower and farther cameras, more clutter)\n"
        "  --max-occluders N    other models in the room, up to N (default 3)\n"
        "  --truncation P       chance that the border cuts the target (default 0.15)\n"
        "  --category C         targets of this Pix3D category only (repeatable)\n"
        "  --camera-prior TSV   cameras from `dmask dataset stats --cameras-out` (default:\n"
        "                       the built-in table of Pix3D S1 test)\n"
        "  --uniform-pose       azimuth uniform in [0, 360), elevation in [0, 60)\n"
        "  --supersampling N    N x N colour samples per pixel (default 2)\n"
        "  --test-images F      s1: share of images in test (default 0.25)\n"
        "  --test-models F      s2: share of each category's models held out (default 0.25)\n"
        "  --jobs N             threads (default: all cores)\n",
        {"library", "out", "images", "seed", "size", "domain", "max-occluders", "truncation",
         "category", "camera-prior", "supersampling", "test-images", "test-models", "jobs",
         "max-triangles", "import-timeout"},
        {"uniform-pose", "square", "json"},
        RunSynthCommand}},
      {"plot",
       {"dmask plot --series FILE --out PNG [--title T] [--x-label L] [--y-label L]",
        "Draws line series (a JSON array of {\"name\", \"x\": [...], \"y\": [...]}) as one\n"
        "chart: the benchmarks' curves (accuracy against training-set share, losses).\n",
        {"series", "out", "title", "x-label", "y-label"},
        {"json"},
        RunPlot}},
      {"sheet",
       {"dmask sheet --cache FILE [--model ID] --out PNG [--json]",
        "Writes a contact sheet of one model's grid (default: the first model).\n",
        {"cache", "model", "out"},
        {"json"},
        RunSheet}},
  };
  return *kCommands;
}

void PrintUsage(std::FILE* stream) {
  std::fprintf(stream, "usage: dmask COMMAND [options]   (dmask COMMAND --help for more)\n\n");
  for (const auto& [name, command] : Commands()) {
    std::fprintf(stream, "  %s\n", command.usage.c_str());
  }
}

int Main(int argc, char** argv) {
  if (argc < 2 || std::string(argv[1]) == "help" || std::string(argv[1]) == "--help") {
    PrintUsage(argc < 2 ? stderr : stdout);
    return argc < 2 ? 2 : 0;
  }
  const std::string name = argv[1];
  auto it = Commands().find(name);
  if (it == Commands().end()) {
    std::fprintf(stderr, "dmask: unknown command '%s' (dmask help lists them)\n", name.c_str());
    return 2;
  }
  const Command& command = it->second;
  std::vector<std::string> rest(argv + 2, argv + argc);
  for (const std::string& arg : rest) {
    if (arg == "--help" || arg == "-h") {
      std::printf("usage: %s\n\n%s", command.usage.c_str(), command.help.c_str());
      return 0;
    }
  }
  auto args = Args::Parse(rest, command.value_options, command.flag_options);
  if (!args.ok()) {
    std::fprintf(stderr, "dmask %s: %s (dmask %s --help)\n", name.c_str(),
                 std::string(args.status().message()).c_str(), name.c_str());
    return 2;
  }
  const absl::Status status = command.run(*args);
  if (!status.ok()) {
    std::fprintf(stderr, "dmask %s: %s\n", name.c_str(), std::string(status.message()).c_str());
    return IsUsageError(status) ? 2 : 1;
  }
  return 0;
}

}  // namespace
}  // namespace dmask

int main(int argc, char** argv) { return dmask::Main(argc, argv); }
