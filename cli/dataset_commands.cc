// dmask dataset and plot: statistics and pictures of pose datasets, and line charts.

#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "cli/commands.h"
#include "codec/image_io.h"
#include "dataset/camera_table.h"
#include "dataset/pix3d.h"
#include "dataset/stats.h"
#include "plot/line_plot.h"
#include "synth/dataset_sheet.h"
#include "util/args.h"
#include "util/file.h"
#include "util/status.h"

namespace dmask {
namespace {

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

}  // namespace

std::vector<NamedCommand> DatasetCommands() {
  return {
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
      {"plot",
       {"dmask plot --series FILE --out PNG [--title T] [--x-label L] [--y-label L]",
        "Draws line series (a JSON array of {\"name\", \"x\": [...], \"y\": [...]}) as one\n"
        "chart: the benchmarks' curves (accuracy against training-set share, losses).\n",
        {"series", "out", "title", "x-label", "y-label"},
        {"json"},
        RunPlot}},
  };
}

}  // namespace dmask
