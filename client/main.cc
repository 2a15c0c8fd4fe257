// dmask-client: the dmask.v1.DMaskService service from the command line.
//
//   dmask-client --server ADDR [--token-file F] [--tls-ca F [--tls-cert F --tls-key F]]
//                [--deadline S] [--json] SUBCOMMAND ...
//     info
//     list-models [--category C] [--page-size N]     (every page unless --page-size)
//     get-model ID
//     get-dmasks ID [--bins A:E,A:E...] [--out DIR]  (PNGs azimuth_{a}_Elevation{e}.png)
//     retrieve --mask PNG [--category C] [--top K] [--exact]
//     pose [--image IMG] --mask PNG [--box X,Y,W,H] [--category C] [--cad ID] [--refine]
//          [--out PNG] [--picture PNG]                (no image: the pose from the mask alone)
//     render MESH [--out DIR]                        (the server renders an uploaded mesh)
//     precompute LIBRARY... [--wait]                 (server-side paths, under its roots)
// Exit status: 0 success, 2 bad command line, 1 any other failure (the
// server's code and message on stderr).

#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "client/dmask_client.h"
#include "client/pose_picture.h"
#include "codec/image_io.h"
#include "util/args.h"
#include "util/file.h"
#include "util/status.h"

namespace dmask {
namespace {

constexpr char kUsage[] =
    "usage: dmask-client --server ADDR [--token-file F] [--tls-ca F [--tls-cert F --tls-key F]]\n"
    "                    [--deadline S] [--json] SUBCOMMAND\n"
    "  info                                   server version, cache, index, grid\n"
    "  list-models [--category C] [--page-size N]\n"
    "  get-model ID\n"
    "  get-dmasks ID [--bins A:E,...] [--out DIR]   writes DIR/azimuth_{a}_Elevation{e}.png\n"
    "  retrieve --mask PNG [--category C] [--top K] [--exact]\n"
    "  pose [--image IMG] --mask PNG [--box X,Y,W,H] [--category C] [--cad ID] [--refine]\n"
    "       [--out PNG] [--picture PNG]       azimuth and elevation by the server's pose model;\n"
    "                                         without --image, from the mask alone (the CAD\n"
    "                                         model's best D-mask view, no network);\n"
    "                                         --refine adds continuous angles (render and\n"
    "                                         compare), --out writes the chosen D-mask,\n"
    "                                         --picture image, mask, D-mask and angles\n"
    "  render MESH [--out DIR]                the mesh's D-mask grid, rendered by the server\n"
    "  precompute LIBRARY... [--wait]         update the served cache from server-side paths\n";

nlohmann::json ModelJson(const v1::Model& model) {
  return {{"id", model.id()},
          {"category", model.category()},
          {"name", model.name()},
          {"triangles", model.triangles()}};
}

nlohmann::json HitsJson(const google::protobuf::RepeatedPtrField<v1::RetrievalHit>& hits) {
  nlohmann::json json = nlohmann::json::array();
  for (const v1::RetrievalHit& hit : hits) {
    json.push_back({{"model_id", hit.model_id()},
                    {"instance", hit.instance()},
                    {"category", hit.category()},
                    {"azimuth_bin", hit.azimuth_bin()},
                    {"elevation_bin", hit.elevation_bin()},
                    {"score", hit.score()}});
  }
  return json;
}

// Writes PNG masks as DIR/azimuth_{a}_Elevation{e}.png (nothing without DIR).
absl::StatusOr<nlohmann::json> WriteMasks(
    const google::protobuf::RepeatedPtrField<v1::DMask>& masks, const std::string& out) {
  nlohmann::json files = nlohmann::json::array();
  if (out.empty()) return files;
  ::mkdir(out.c_str(), 0755);
  for (const v1::DMask& mask : masks) {
    const std::string path = absl::StrCat(out, "/azimuth_", mask.bin().azimuth(), "_Elevation",
                                          mask.bin().elevation(), ".png");
    AtomicFileWriter writer;
    DMASK_RETURN_IF_ERROR(writer.Open(path));
    DMASK_RETURN_IF_ERROR(writer.Write(mask.data()));
    DMASK_RETURN_IF_ERROR(writer.Commit());
    files.push_back(path);
  }
  return files;
}

void Print(const Args& args, const nlohmann::json& json, const std::string& text) {
  if (args.Has("json")) {
    std::cout << json.dump(2) << "\n";
  } else {
    std::cout << text;
  }
}

// dmask-client info
absl::Status RunInfo(const Args& args, DMaskClient& client,
                     const std::vector<std::string>& operands) {
  DMASK_ASSIGN_OR_RETURN(const v1::ServerInfo info, client.GetServerInfo());
  nlohmann::json categories = nlohmann::json::array();
  for (const std::string& category : info.categories()) categories.push_back(category);
  Print(args,
        {{"version", info.version()},
         {"cache_path", info.cache_path()},
         {"cache_content_hash", info.cache_content_hash()},
         {"index_path", info.index_path()},
         {"index_source_hash", info.index_source_hash()},
         {"azimuth_bins", info.grid().azimuth_bins()},
         {"elevation_bins", info.grid().elevation_bins()},
         {"mask_size", info.mask_size()},
         {"model_count", info.model_count()},
         {"categories", categories}},
        absl::StrCat("dmask ", info.version(), " serving ", info.cache_path(), " (",
                     info.model_count(), " models, ", info.grid().azimuth_bins(), "x",
                     info.grid().elevation_bins(), " bins, index ",
                     info.index_path().empty() ? "none" : info.index_path(), ")\n"));
  return absl::OkStatus();
}

// dmask-client list-models
absl::Status RunListModels(const Args& args, DMaskClient& client,
                           const std::vector<std::string>& operands) {
  v1::ListModelsRequest request;
  request.set_category(args.Get("category"));
  DMASK_ASSIGN_OR_RETURN(const int page_size, args.GetInt("page-size", 0, 0, 1000));
  request.set_page_size(page_size);
  nlohmann::json models = nlohmann::json::array();
  std::string text;
  do {
    DMASK_ASSIGN_OR_RETURN(const v1::ListModelsResponse page, client.ListModels(request));
    for (const v1::Model& model : page.models()) {
      models.push_back(ModelJson(model));
      absl::StrAppend(&text, model.id(), "\t", model.category(), "\n");
    }
    request.set_page_token(page.next_page_token());
  } while (!request.page_token().empty() && page_size == 0);
  Print(args, {{"models", models}, {"next_page_token", request.page_token()}}, text);
  return absl::OkStatus();
}

// dmask-client get-model
absl::Status RunGetModel(const Args& args, DMaskClient& client,
                         const std::vector<std::string>& operands) {
  if (operands.size() != 1) return UsageError("get-model takes one ID");
  DMASK_ASSIGN_OR_RETURN(const v1::Model model, client.GetModel(operands[0]));
  Print(args, ModelJson(model),
        absl::StrCat(model.id(), "\t", model.category(), "\t", model.name(), "\t",
                     model.triangles(), " triangles\n"));
  return absl::OkStatus();
}

// dmask-client get-dmasks
absl::Status RunGetDMasks(const Args& args, DMaskClient& client,
                          const std::vector<std::string>& operands) {
  if (operands.size() != 1) return UsageError("get-dmasks takes one ID");
  v1::GetDMasksRequest request;
  request.set_model_id(operands[0]);
  request.set_encoding(v1::PNG);
  if (args.Has("bins")) {
    for (const absl::string_view bin : absl::StrSplit(args.Get("bins"), ',')) {
      const std::vector<std::string> parts = absl::StrSplit(bin, ':');
      int azimuth = 0, elevation = 0;
      if (parts.size() != 2 || !absl::SimpleAtoi(parts[0], &azimuth) ||
          !absl::SimpleAtoi(parts[1], &elevation)) {
        return UsageError(absl::StrCat("--bins: expected A:E, got '", bin, "'"));
      }
      v1::Bin* added = request.add_bins();
      added->set_azimuth(azimuth);
      added->set_elevation(elevation);
    }
  }
  DMASK_ASSIGN_OR_RETURN(const v1::GetDMasksResponse reply, client.GetDMasks(request));
  const std::string out = args.Get("out");
  DMASK_ASSIGN_OR_RETURN(const nlohmann::json files, WriteMasks(reply.masks(), out));
  Print(args, {{"model_id", reply.model_id()}, {"masks", reply.masks_size()}, {"files", files}},
        absl::StrCat(reply.masks_size(), " D-masks of ", reply.model_id(),
                     out.empty() ? "" : absl::StrCat(" written to ", out), "\n"));
  return absl::OkStatus();
}

// dmask-client retrieve
absl::Status RunRetrieve(const Args& args, DMaskClient& client,
                         const std::vector<std::string>& operands) {
  if (!args.Has("mask")) return UsageError("retrieve needs --mask PNG");
  v1::RetrieveRequest request;
  DMASK_ASSIGN_OR_RETURN(*request.mutable_mask()->mutable_png(), ReadFile(args.Get("mask")));
  request.set_category(args.Get("category"));
  DMASK_ASSIGN_OR_RETURN(const int top, args.GetInt("top", 5, 1, 1000));
  request.set_top_k(top);
  request.set_exact(args.Has("exact"));
  DMASK_ASSIGN_OR_RETURN(const v1::RetrieveResponse reply, client.Retrieve(request));
  std::string text;
  for (const v1::RetrievalHit& hit : reply.hits()) {
    absl::StrAppend(&text, absl::StrFormat("%.4f  %s  (%s)  azimuth bin %d, elevation bin %d\n",
                                           hit.score(), hit.model_id(), hit.category(),
                                           hit.azimuth_bin(), hit.elevation_bin()));
  }
  nlohmann::json json = {{"hits", HitsJson(reply.hits())}, {"models", HitsJson(reply.models())}};
  if (reply.fine_size() > 0) {
    // The server's fine rerank (index/fine_rerank.h): `models` come in its order.
    absl::StrAppend(&text, "reranked on finer views (IoU + prior):\n");
    json["fine"] = nlohmann::json::array();
    for (const v1::FineView& view : reply.fine()) {
      absl::StrAppend(&text,
                      absl::StrFormat("%.4f  %s  azimuth %.1f, elevation %.1f, distance %.1f (IoU "
                                      "%.4f)\n",
                                      view.fit(), view.model_id(), view.azimuth_deg(),
                                      view.elevation_deg(), view.distance(), view.iou()));
      json["fine"].push_back({{"model_id", view.model_id()},
                              {"azimuth_deg", view.azimuth_deg()},
                              {"elevation_deg", view.elevation_deg()},
                              {"distance", view.distance()},
                              {"iou", view.iou()},
                              {"fit", view.fit()}});
    }
  }
  Print(args, json, text);
  return absl::OkStatus();
}

// dmask-client pose
absl::Status RunPose(const Args& args, DMaskClient& client,
                     const std::vector<std::string>& operands) {
  if (!args.Has("mask")) return UsageError("pose needs --mask (and --image for the pose model)");
  if (!args.Has("image") && (args.Has("box") || args.Has("picture"))) {
    return UsageError("--box and --picture need --image");
  }
  v1::EstimatePoseRequest request;
  if (args.Has("image")) {
    DMASK_ASSIGN_OR_RETURN(*request.mutable_image(), ReadFile(args.Get("image")));
  }
  DMASK_ASSIGN_OR_RETURN(*request.mutable_mask()->mutable_png(), ReadFile(args.Get("mask")));
  if (args.Has("box")) {
    const std::vector<std::string> parts = absl::StrSplit(args.Get("box"), ',');
    double values[4];
    if (parts.size() != 4 || !absl::SimpleAtod(parts[0], &values[0]) ||
        !absl::SimpleAtod(parts[1], &values[1]) || !absl::SimpleAtod(parts[2], &values[2]) ||
        !absl::SimpleAtod(parts[3], &values[3])) {
      return UsageError(absl::StrCat("--box: expected X,Y,W,H, got '", args.Get("box"), "'"));
    }
    request.mutable_box()->set_x(values[0]);
    request.mutable_box()->set_y(values[1]);
    request.mutable_box()->set_width(values[2]);
    request.mutable_box()->set_height(values[3]);
  }
  request.set_category(args.Get("category"));
  request.set_cad_id(args.Get("cad"));
  request.set_dmask_encoding(v1::PNG);
  request.set_refine(args.Has("refine"));
  DMASK_ASSIGN_OR_RETURN(const v1::PoseEstimate reply, client.EstimatePose(request));
  if (args.Has("out")) {
    DMASK_RETURN_IF_ERROR(WriteFileAtomically(args.Get("out"), reply.dmask().data()));
  }
  if (args.Has("picture")) {
    const cv::Rect2d box(request.box().x(), request.box().y(), request.box().width(),
                         request.box().height());
    DMASK_ASSIGN_OR_RETURN(const cv::Mat3b picture,
                           PosePicture(request.image(), request.mask().png(), box, reply));
    DMASK_ASSIGN_OR_RETURN(const std::vector<uint8_t> png, EncodeImageBytes(".png", picture));
    DMASK_RETURN_IF_ERROR(
        WriteFileAtomically(args.Get("picture"), std::string(png.begin(), png.end())));
  }
  nlohmann::json refined;
  std::string refined_text;
  if (reply.has_refined()) {
    refined = {{"azimuth_deg", reply.refined().azimuth_deg()},
               {"elevation_deg", reply.refined().elevation_deg()},
               {"inplane_deg", reply.refined().inplane_deg()},
               {"iou", reply.refined().iou()}};
    refined_text =
        absl::StrFormat("refined: azimuth %.1f°, elevation %.1f°, in-plane %.1f° (IoU %.3f)\n",
                        reply.refined().azimuth_deg(), reply.refined().elevation_deg(),
                        reply.refined().inplane_deg(), reply.refined().iou());
  }
  nlohmann::json candidates = nlohmann::json::array();
  for (const v1::PoseCandidate& candidate : reply.candidates()) {
    candidates.push_back({{"azimuth_bin", candidate.azimuth_bin()},
                          {"probability", candidate.probability()},
                          {"score", candidate.score()}});
  }
  nlohmann::json answer = {
      {"azimuth_bin", reply.bin().azimuth()},
      {"elevation_bin", reply.bin().elevation()},
      {"azimuth_deg", reply.azimuth_deg()},
      {"elevation_deg", reply.elevation_deg()},
      {"azimuth_probabilities", std::vector<float>(reply.azimuth_probabilities().begin(),
                                                   reply.azimuth_probabilities().end())},
      {"elevation_probabilities", std::vector<float>(reply.elevation_probabilities().begin(),
                                                     reply.elevation_probabilities().end())},
      {"candidates", candidates},
      {"method", reply.method()},
      {"cad_id", reply.cad_id()},
      {"instance", reply.instance()},
      {"category", reply.category()},
      {"cad_retrieved", reply.cad_retrieved()},
      {"retrieval_score", reply.retrieval_score()}};
  if (reply.has_refined()) answer["refined"] = refined;
  if (reply.ranked_size() > 0) {
    nlohmann::json ranked = nlohmann::json::array();
    for (const v1::RankedModel& model : reply.ranked()) {
      ranked.push_back({{"cad_id", model.cad_id()},
                        {"instance", model.instance()},
                        {"iou", model.iou()},
                        {"fit", model.fit()}});
    }
    answer["ranked"] = ranked;
  }
  Print(args, answer,
        absl::StrCat(
            absl::StrFormat("azimuth %.0f° (bin %d), elevation %.0f° (bin %d); CAD %s (%s, %s)\n",
                            reply.azimuth_deg(), reply.bin().azimuth(), reply.elevation_deg(),
                            reply.bin().elevation(), reply.cad_id(), reply.category(),
                            reply.cad_retrieved() ? "retrieved" : "given"),
            refined_text));
  return absl::OkStatus();
}

// dmask-client render
absl::Status RunRender(const Args& args, DMaskClient& client,
                       const std::vector<std::string>& operands) {
  if (operands.size() != 1) return UsageError("render takes one MESH file");
  v1::RenderDMasksRequest request;
  DMASK_ASSIGN_OR_RETURN(*request.mutable_mesh(), ReadFile(operands[0]));
  const size_t dot = operands[0].rfind('.');
  request.set_format(dot == std::string::npos ? "" : operands[0].substr(dot + 1));
  request.set_encoding(v1::PNG);
  DMASK_ASSIGN_OR_RETURN(const v1::RenderDMasksResponse reply, client.RenderDMasks(request));
  DMASK_ASSIGN_OR_RETURN(const nlohmann::json files, WriteMasks(reply.masks(), args.Get("out")));
  Print(args,
        {{"mesh", operands[0]},
         {"triangles", reply.triangles()},
         {"masks", reply.masks_size()},
         {"files", files}},
        absl::StrCat(reply.masks_size(), " D-masks of ", operands[0], " (", reply.triangles(),
                     " triangles)\n"));
  return absl::OkStatus();
}

// dmask-client precompute
absl::Status RunPrecompute(const Args& args, DMaskClient& client,
                           const std::vector<std::string>& operands) {
  if (operands.empty()) return UsageError("precompute takes LIBRARY paths on the server");
  v1::PrecomputeRequest request;
  for (const std::string& library : operands) request.add_libraries(library);
  request.set_wait(args.Has("wait"));
  const bool terminal = isatty(STDERR_FILENO) != 0;
  DMASK_ASSIGN_OR_RETURN(
      const v1::PrecomputeProgress last,
      client.Precompute(request, [terminal](const v1::PrecomputeProgress& message) {
        if (terminal && !message.finished()) {
          std::fprintf(stderr, "\rprecompute %lld/%lld %-40.40s",
                       static_cast<long long>(message.done()),
                       static_cast<long long>(message.total()), message.model_id().c_str());
        }
      }));
  if (terminal) std::fprintf(stderr, "\n");
  Print(args,
        {{"models", last.models()},
         {"rendered", last.rendered()},
         {"reused", last.reused()},
         {"skipped", last.skipped()},
         {"cache_content_hash", last.cache_content_hash()}},
        absl::StrCat("served cache now holds ", last.models(), " models (", last.rendered(),
                     " rendered, ", last.reused(), " reused, ", last.skipped(), " skipped)\n"));
  return absl::OkStatus();
}

using Subcommand = absl::Status (*)(const Args&, DMaskClient&, const std::vector<std::string>&);

constexpr struct {
  const char* name;
  Subcommand run;
} kSubcommands[] = {
    {"info", RunInfo},          {"list-models", RunListModels},
    {"get-model", RunGetModel}, {"get-dmasks", RunGetDMasks},
    {"retrieve", RunRetrieve},  {"pose", RunPose},
    {"render", RunRender},      {"precompute", RunPrecompute},
};

absl::Status Run(const Args& args) {
  if (args.positionals().empty()) return UsageError(kUsage);
  ClientOptions options;
  options.server = args.Get("server", options.server);
  DMASK_ASSIGN_OR_RETURN(options.deadline_seconds,
                         args.GetDouble("deadline", options.deadline_seconds, 0.001, 3600));
  if (args.Has("token-file")) {
    DMASK_ASSIGN_OR_RETURN(const std::string token, ReadFile(args.Get("token-file"), 1 << 16));
    options.token = std::string(absl::StripAsciiWhitespace(token));
  }
  options.tls_ca_file = args.Get("tls-ca");
  options.tls_cert_file = args.Get("tls-cert");
  options.tls_key_file = args.Get("tls-key");
  const std::string& command = args.positionals()[0];
  for (const auto& subcommand : kSubcommands) {
    if (command != subcommand.name) continue;
    DMASK_ASSIGN_OR_RETURN(auto client, DMaskClient::Connect(options));
    const std::vector<std::string> operands(args.positionals().begin() + 1,
                                            args.positionals().end());
    return subcommand.run(args, *client, operands);
  }
  return UsageError(absl::StrCat("unknown subcommand '", command, "'\n", kUsage));
}

}  // namespace
}  // namespace dmask

int main(int argc, char** argv) try {
  const std::vector<std::string> argv_list(argv + 1, argv + argc);
  for (const std::string& arg : argv_list) {
    if (arg == "--help" || arg == "-h") {
      std::fputs(dmask::kUsage, stdout);
      return 0;
    }
  }
  auto args = dmask::Args::Parse(
      argv_list,
      {"server", "token-file", "tls-ca", "tls-cert", "tls-key", "deadline", "category", "page-size",
       "bins", "out", "mask", "top", "image", "box", "cad", "picture"},
      {"json", "exact", "refine"});
  absl::Status status = args.ok() ? dmask::Run(*args) : args.status();
  if (status.ok()) return 0;
  std::fprintf(stderr, "dmask-client: %s\n", std::string(status.message()).c_str());
  return dmask::IsUsageError(status) ? 2 : 1;
} catch (const std::exception& error) {
  std::fprintf(stderr, "dmask-client: %s\n", error.what());
  return 1;
}
