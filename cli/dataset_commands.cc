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
#include "util/flags.h"
#include "util/status.h"

namespace dmask {
namespace {

struct DatasetState {
  DatasetStatsOptions stats;
  Pix3dFilter filter;
  std::string plot, cameras_out;
  std::string out;            // sheet
  int count = 8, tile = 160;  // sheet
  bool json = false;
};

void BindDataset(Flags* flags, DatasetState* state) {
  flags->String("plot", &state->plot, "PNG", "also draw the histograms")
      .Double("step", &state->stats.histogram_step_deg, 1, 90, "histogram step")
      .Metavar("DEG");
  BindGridBins(flags, &state->stats.grid);
  flags->Repeated("category", &state->filter.categories, "C", "only this category (repeatable)")
      .Switch("no-truncated", &state->filter.drop_truncated, "drop samples flagged truncated")
      .Switch("no-occluded", &state->filter.drop_occluded, "drop samples flagged occluded")
      .Custom("split", "S",
              "all, or the samples whose image number is even or odd (the real-data protocol: "
              "choose on even, report on odd)",
              [state](const std::string& text) {
                const absl::StatusOr<Pix3dSplit> split = ParsePix3dSplit(text);
                if (!split.ok()) return UsageError(absl::StrCat("--", split.status().message()));
                state->filter.split = *split;
                return absl::OkStatus();
              })
      .Default("all")
      .String("cameras-out", &state->cameras_out, "TSV",
              "write the camera table that `dmask synth --camera-prior` and `dmask pose "
              "--view-prior` read (azimuth, elevation, in-plane, field of view, box fill, aspect)")
      .String("out", &state->out, "PNG", "sheet: the contact sheet (required)")
      .Int("count", &state->count, 1, 200, "sheet: rows, spread over the dataset")
      .Int("tile", &state->tile, 32, 1024, "sheet: tile side in pixels")
      .Metavar("S")
      .Switch("json", &state->json, "print the result as JSON");
}

absl::Status RunDatasetSheet(const Args& args, const DatasetState& state) {
  if (state.out.empty()) return UsageError("--out is required");
  DMASK_ASSIGN_OR_RETURN(const cv::Mat3b sheet,
                         DatasetContactSheet(args.positionals()[1], state.count, state.tile));
  DMASK_RETURN_IF_ERROR(WriteImage(state.out, sheet));
  if (state.json) {
    PrintJson({{"dataset", args.positionals()[1]}, {"out", state.out}, {"images", state.count}});
  } else {
    std::cout << "wrote a contact sheet of " << args.positionals()[1] << " to " << state.out
              << "\n";
  }
  return absl::OkStatus();
}

absl::Status RunDataset(const Args& args, DatasetState& state) {
  if (args.positionals().size() == 2 && args.positionals()[0] == "sheet") {
    return RunDatasetSheet(args, state);
  }
  if (args.positionals().size() != 2 || args.positionals()[0] != "stats") {
    return UsageError(
        "usage: dmask dataset stats FILE [--json] [--plot PNG] | dmask dataset sheet DIR --out "
        "PNG");
  }
  const std::string& path = args.positionals()[1];
  DMASK_ASSIGN_OR_RETURN(std::vector<Pix3dSample> samples, ReadPix3dAnnotations(path));
  samples = FilterSamples(std::move(samples), state.filter);
  const DatasetStats stats = ComputeDatasetStats(samples, state.stats);
  if (!state.plot.empty()) {
    DMASK_RETURN_IF_ERROR(WriteImage(state.plot, PlotStats(stats, path)));
  }
  if (!state.cameras_out.empty()) {
    DMASK_RETURN_IF_ERROR(WriteFileAtomically(state.cameras_out, CameraTableTsv(samples, path)));
  }
  if (state.json) {
    nlohmann::json json = StatsToJson(stats);
    json["file"] = path;
    PrintJson(json);
  } else {
    std::cout << path << ": " << StatsToText(stats);
  }
  return absl::OkStatus();
}

struct PlotState {
  std::string series, out;
  LinePlotOptions plot;
  bool json = false;
};

void BindPlot(Flags* flags, PlotState* state) {
  flags->String("series", &state->series, "FILE", "the series")
      .Required()
      .String("out", &state->out, "PNG", "the chart")
      .Required()
      .String("title", &state->plot.title, "T", "the chart's title")
      .String("x-label", &state->plot.x_label, "L", "the x axis' label")
      .String("y-label", &state->plot.y_label, "L", "the y axis' label")
      .Switch("json", &state->json, "print the result as JSON");
}

absl::Status RunPlot(const Args&, PlotState& state) {
  DMASK_ASSIGN_OR_RETURN(const std::string text, ReadFile(state.series, 1 << 24));
  const nlohmann::json json = nlohmann::json::parse(text, nullptr, false);
  if (!json.is_array()) {
    return absl::InvalidArgumentError(
        absl::StrCat(state.series, ": not a JSON array of {name, x, y}"));
  }
  std::vector<LineSeries> series;
  for (const nlohmann::json& entry : json) {
    LineSeries line;
    try {
      line.name = entry.at("name").get<std::string>();
      line.x = entry.at("x").get<std::vector<double>>();
      line.y = entry.at("y").get<std::vector<double>>();
    } catch (const nlohmann::json::exception&) {
      return absl::InvalidArgumentError(
          absl::StrCat(state.series, ": series ", series.size(), " needs name, x and y (numbers)"));
    }
    if (line.x.size() != line.y.size()) {
      return absl::InvalidArgumentError(absl::StrCat(state.series, ": series '", line.name,
                                                     "' has ", line.x.size(), " x and ",
                                                     line.y.size(), " y values"));
    }
    series.push_back(std::move(line));
  }
  DMASK_RETURN_IF_ERROR(WriteImage(state.out, LinePlot(series, state.plot)));
  if (state.json) PrintJson({{"out", state.out}, {"series", series.size()}});
  return absl::OkStatus();
}

}  // namespace

std::vector<NamedCommand> DatasetCommands() {
  return {
      {"dataset",
       TakesOperands(BoundCommand<DatasetState>(
           "dmask dataset (stats FILE [--json] [--plot PNG] [--cameras-out TSV] | sheet DIR --out "
           "PNG)",
           "Statistics of a pose dataset's annotations (a pix3d.json or a Mesh R-CNN split):\n"
           "samples per category, truncation and occlusion flags, azimuth / elevation / in-plane\n"
           "histograms (angles by the geometry spec's formulas) and the spec's bins.\n"
           "dmask dataset sheet DIR --out PNG: a contact sheet of a synthetic dataset (photo,\n"
           "masks, normals, re-shading, depth per row).\n",
           BindDataset, RunDataset))},
      {"plot",
       BoundCommand<PlotState>(
           "dmask plot --series FILE --out PNG [--title T] [--x-label L] [--y-label L]",
           "Draws line series (a JSON array of {\"name\", \"x\": [...], \"y\": [...]}) as one\n"
           "chart: the benchmarks' curves (accuracy against training-set share, losses).\n",
           BindPlot, RunPlot)},
  };
}

}  // namespace dmask
