// dmask-client: the dmask.v1.DMaskService service from the command line.
//
//   dmask-client [--server ADDR] [--token-file F] [--tls-ca F [--tls-cert F --tls-key F]]
//                [--deadline S] [--json] SUBCOMMAND [operands] [options]
//
// Each subcommand's options are bound to the fields of its state (util/flags.h),
// beside the connection's (ClientOptions): the help comes from the bindings
// (dmask-client --help, dmask-client SUBCOMMAND --help), and an option another
// subcommand takes is refused. Exit status: 0 success, 2 bad command line, 1
// any other failure (the server's code and message on stderr).

#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <set>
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
#include "util/flags.h"
#include "util/status.h"

namespace dmask {
namespace {

// The connection, and how answers are printed: every subcommand's.
struct Connection {
  ClientOptions client;
  std::string token_file;  // read into client.token
  bool json = false;
};

void BindConnection(Flags* flags, Connection* state) {
  ClientOptions& client = state->client;
  flags->String("server", &client.server, "ADDR", "the server's HOST:PORT")
      .String("token-file", &state->token_file, "F",
              "send 'authorization: Bearer <token>' (the file's content)")
      .String("tls-ca", &client.tls_ca_file, "F", "TLS: verify the server by these PEM roots")
      .String("tls-cert", &client.tls_cert_file, "F", "mTLS: this PEM client certificate")
      .String("tls-key", &client.tls_key_file, "F", "mTLS: the certificate's PEM key")
      .Double("deadline", &client.deadline_seconds, 0.001, 3600,
              "seconds per call, retries included")
      .Metavar("S")
      .Switch("json", &state->json, "print the answer as JSON");
}

absl::StatusOr<std::unique_ptr<DMaskClient>> Connect(const Connection& connection) {
  ClientOptions options = connection.client;
  if (!connection.token_file.empty()) {
    DMASK_ASSIGN_OR_RETURN(const std::string token, ReadFile(connection.token_file, 1 << 16));
    options.token = std::string(absl::StripAsciiWhitespace(token));
  }
  return DMaskClient::Connect(options);
}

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

void Print(bool json_wanted, const nlohmann::json& json, const std::string& text) {
  if (json_wanted) {
    std::cout << json.dump(2) << "\n";
  } else {
    std::cout << text;
  }
}

// The subcommand's operands: the positionals after its name.
std::vector<std::string> Operands(const Args& args) {
  return {args.positionals().begin() + 1, args.positionals().end()};
}

// dmask-client info
struct InfoState {
  Connection global;
};

void BindInfo(Flags*, InfoState*) {}

absl::Status RunInfo(const Args& args, InfoState& state) {
  if (!Operands(args).empty()) return UsageError("info takes no operands");
  DMASK_ASSIGN_OR_RETURN(auto client, Connect(state.global));
  DMASK_ASSIGN_OR_RETURN(const v1::ServerInfo info, client->GetServerInfo());
  nlohmann::json categories = nlohmann::json::array();
  for (const std::string& category : info.categories()) categories.push_back(category);
  Print(state.global.json,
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
struct ListModelsState {
  Connection global;
  std::string category;
  int page_size = 0;  // 0: every page
};

void BindListModels(Flags* flags, ListModelsState* state) {
  flags->String("category", &state->category, "C", "this category's models only")
      .Int("page-size", &state->page_size, 0, 1000, "one page of N models")
      .Default("every page");
}

absl::Status RunListModels(const Args& args, ListModelsState& state) {
  if (!Operands(args).empty()) return UsageError("list-models takes no operands");
  DMASK_ASSIGN_OR_RETURN(auto client, Connect(state.global));
  v1::ListModelsRequest request;
  request.set_category(state.category);
  request.set_page_size(state.page_size);
  nlohmann::json models = nlohmann::json::array();
  std::string text;
  do {
    DMASK_ASSIGN_OR_RETURN(const v1::ListModelsResponse page, client->ListModels(request));
    for (const v1::Model& model : page.models()) {
      models.push_back(ModelJson(model));
      absl::StrAppend(&text, model.id(), "\t", model.category(), "\n");
    }
    request.set_page_token(page.next_page_token());
  } while (!request.page_token().empty() && state.page_size == 0);
  Print(state.global.json, {{"models", models}, {"next_page_token", request.page_token()}}, text);
  return absl::OkStatus();
}

// dmask-client get-model
struct GetModelState {
  Connection global;
};

void BindGetModel(Flags*, GetModelState*) {}

absl::Status RunGetModel(const Args& args, GetModelState& state) {
  const std::vector<std::string> operands = Operands(args);
  if (operands.size() != 1) return UsageError("get-model takes one ID");
  DMASK_ASSIGN_OR_RETURN(auto client, Connect(state.global));
  DMASK_ASSIGN_OR_RETURN(const v1::Model model, client->GetModel(operands[0]));
  Print(state.global.json, ModelJson(model),
        absl::StrCat(model.id(), "\t", model.category(), "\t", model.name(), "\t",
                     model.triangles(), " triangles\n"));
  return absl::OkStatus();
}

// dmask-client get-dmasks
struct GetDMasksState {
  Connection global;
  std::vector<std::pair<int, int>> bins;  // (azimuth, elevation); empty: all
  std::string out;                        // empty: write none
};

void BindGetDMasks(Flags* flags, GetDMasksState* state) {
  flags
      ->Custom("bins", "A:E,...", "only these bins (azimuth:elevation)",
               [state](const std::string& text) {
                 for (const absl::string_view bin : absl::StrSplit(text, ',')) {
                   const std::vector<std::string> parts = absl::StrSplit(bin, ':');
                   int azimuth = 0, elevation = 0;
                   if (parts.size() != 2 || !absl::SimpleAtoi(parts[0], &azimuth) ||
                       !absl::SimpleAtoi(parts[1], &elevation)) {
                     return UsageError(absl::StrCat("--bins: expected A:E, got '", bin, "'"));
                   }
                   state->bins.emplace_back(azimuth, elevation);
                 }
                 return absl::OkStatus();
               })
      .Default("all")
      .String("out", &state->out, "DIR", "writes DIR/azimuth_{a}_Elevation{e}.png");
}

absl::Status RunGetDMasks(const Args& args, GetDMasksState& state) {
  const std::vector<std::string> operands = Operands(args);
  if (operands.size() != 1) return UsageError("get-dmasks takes one ID");
  DMASK_ASSIGN_OR_RETURN(auto client, Connect(state.global));
  v1::GetDMasksRequest request;
  request.set_model_id(operands[0]);
  request.set_encoding(v1::PNG);
  for (const auto& [azimuth, elevation] : state.bins) {
    v1::Bin* added = request.add_bins();
    added->set_azimuth(azimuth);
    added->set_elevation(elevation);
  }
  DMASK_ASSIGN_OR_RETURN(const v1::GetDMasksResponse reply, client->GetDMasks(request));
  DMASK_ASSIGN_OR_RETURN(const nlohmann::json files, WriteMasks(reply.masks(), state.out));
  Print(state.global.json,
        {{"model_id", reply.model_id()}, {"masks", reply.masks_size()}, {"files", files}},
        absl::StrCat(reply.masks_size(), " D-masks of ", reply.model_id(),
                     state.out.empty() ? "" : absl::StrCat(" written to ", state.out), "\n"));
  return absl::OkStatus();
}

// dmask-client retrieve
struct RetrieveState {
  Connection global;
  std::string mask, category;
  int top = 5;
  bool exact = false;
};

void BindRetrieve(Flags* flags, RetrieveState* state) {
  flags->String("mask", &state->mask, "PNG", "the object mask (grey >= 128 is the object)")
      .Required()
      .String("category", &state->category, "C", "retrieve among this category's models")
      .Int("top", &state->top, 1, 1000, "the best K answers")
      .Metavar("K")
      .Switch("exact", &state->exact, "brute-force template matching over every gallery mask");
}

absl::Status RunRetrieve(const Args& args, RetrieveState& state) {
  if (!Operands(args).empty()) return UsageError("retrieve takes no operands");
  v1::RetrieveRequest request;
  DMASK_ASSIGN_OR_RETURN(*request.mutable_mask()->mutable_png(), ReadFile(state.mask));
  request.set_category(state.category);
  request.set_top_k(state.top);
  request.set_exact(state.exact);
  DMASK_ASSIGN_OR_RETURN(auto client, Connect(state.global));
  DMASK_ASSIGN_OR_RETURN(const v1::RetrieveResponse reply, client->Retrieve(request));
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
  Print(state.global.json, json, text);
  return absl::OkStatus();
}

// dmask-client pose
struct PoseState {
  Connection global;
  std::string image, mask, category, cad, out, picture;
  bool has_box = false;
  double box[4] = {0, 0, 0, 0};  // X, Y, W, H
  bool refine = false;
};

void BindPose(Flags* flags, PoseState* state) {
  flags
      ->String("image", &state->image, "IMG",
               "the photograph: the server's pose model answers; without it, the pose from the "
               "mask alone (the CAD model's best D-mask view, no network)")
      .String("mask", &state->mask, "PNG", "the object's mask (grey >= 128 is the object)")
      .Required()
      .Custom("box", "X,Y,W,H", "the object's box in the image (with --image)",
              [state](const std::string& text) {
                const std::vector<std::string> parts = absl::StrSplit(text, ',');
                bool ok = parts.size() == 4;
                for (size_t i = 0; ok && i < 4; ++i) {
                  ok = absl::SimpleAtod(parts[i], &state->box[i]);
                }
                if (!ok)
                  return UsageError(absl::StrCat("--box: expected X,Y,W,H, got '", text, "'"));
                state->has_box = true;
                return absl::OkStatus();
              })
      .Default("the mask's")
      .String("category", &state->category, "C", "retrieve among this category's models")
      .String("cad", &state->cad, "ID", "this CAD model of the served cache, no retrieval")
      .Switch("refine", &state->refine, "add continuous angles (render and compare)")
      .String("out", &state->out, "PNG", "write the chosen D-mask")
      .String("picture", &state->picture, "PNG",
              "write image, mask, D-mask and angles in one picture (with --image)");
}

absl::Status RunPose(const Args& args, PoseState& state) {
  if (!Operands(args).empty()) return UsageError("pose takes no operands");
  if (state.image.empty() && (state.has_box || !state.picture.empty())) {
    return UsageError("--box and --picture need --image");
  }
  v1::EstimatePoseRequest request;
  if (!state.image.empty()) {
    DMASK_ASSIGN_OR_RETURN(*request.mutable_image(), ReadFile(state.image));
  }
  DMASK_ASSIGN_OR_RETURN(*request.mutable_mask()->mutable_png(), ReadFile(state.mask));
  if (state.has_box) {
    request.mutable_box()->set_x(state.box[0]);
    request.mutable_box()->set_y(state.box[1]);
    request.mutable_box()->set_width(state.box[2]);
    request.mutable_box()->set_height(state.box[3]);
  }
  request.set_category(state.category);
  request.set_cad_id(state.cad);
  request.set_dmask_encoding(v1::PNG);
  request.set_refine(state.refine);
  DMASK_ASSIGN_OR_RETURN(auto client, Connect(state.global));
  DMASK_ASSIGN_OR_RETURN(const v1::PoseEstimate reply, client->EstimatePose(request));
  if (!state.out.empty()) {
    DMASK_RETURN_IF_ERROR(WriteFileAtomically(state.out, reply.dmask().data()));
  }
  if (!state.picture.empty()) {
    const cv::Rect2d box(request.box().x(), request.box().y(), request.box().width(),
                         request.box().height());
    DMASK_ASSIGN_OR_RETURN(const cv::Mat3b picture,
                           PosePicture(request.image(), request.mask().png(), box, reply));
    DMASK_ASSIGN_OR_RETURN(const std::vector<uint8_t> png, EncodeImageBytes(".png", picture));
    DMASK_RETURN_IF_ERROR(WriteFileAtomically(state.picture, std::string(png.begin(), png.end())));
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
  Print(state.global.json, answer,
        absl::StrCat(
            absl::StrFormat("azimuth %.0f° (bin %d), elevation %.0f° (bin %d); CAD %s (%s, %s)\n",
                            reply.azimuth_deg(), reply.bin().azimuth(), reply.elevation_deg(),
                            reply.bin().elevation(), reply.cad_id(), reply.category(),
                            reply.cad_retrieved() ? "retrieved" : "given"),
            refined_text));
  return absl::OkStatus();
}

// dmask-client render
struct RenderState {
  Connection global;
  std::string out;  // empty: write none
};

void BindRender(Flags* flags, RenderState* state) {
  flags->String("out", &state->out, "DIR", "writes DIR/azimuth_{a}_Elevation{e}.png");
}

absl::Status RunRender(const Args& args, RenderState& state) {
  const std::vector<std::string> operands = Operands(args);
  if (operands.size() != 1) return UsageError("render takes one MESH file");
  v1::RenderDMasksRequest request;
  DMASK_ASSIGN_OR_RETURN(*request.mutable_mesh(), ReadFile(operands[0]));
  const size_t dot = operands[0].rfind('.');
  request.set_format(dot == std::string::npos ? "" : operands[0].substr(dot + 1));
  request.set_encoding(v1::PNG);
  DMASK_ASSIGN_OR_RETURN(auto client, Connect(state.global));
  DMASK_ASSIGN_OR_RETURN(const v1::RenderDMasksResponse reply, client->RenderDMasks(request));
  DMASK_ASSIGN_OR_RETURN(const nlohmann::json files, WriteMasks(reply.masks(), state.out));
  Print(state.global.json,
        {{"mesh", operands[0]},
         {"triangles", reply.triangles()},
         {"masks", reply.masks_size()},
         {"files", files}},
        absl::StrCat(reply.masks_size(), " D-masks of ", operands[0], " (", reply.triangles(),
                     " triangles)\n"));
  return absl::OkStatus();
}

// dmask-client precompute
struct PrecomputeState {
  Connection global;
  bool wait = false;
};

void BindPrecompute(Flags* flags, PrecomputeState* state) {
  flags->Switch("wait", &state->wait, "wait for a job already running instead of failing");
}

absl::Status RunPrecompute(const Args& args, PrecomputeState& state) {
  const std::vector<std::string> operands = Operands(args);
  if (operands.empty()) return UsageError("precompute takes LIBRARY paths on the server");
  v1::PrecomputeRequest request;
  for (const std::string& library : operands) request.add_libraries(library);
  request.set_wait(state.wait);
  DMASK_ASSIGN_OR_RETURN(auto client, Connect(state.global));
  const bool terminal = isatty(STDERR_FILENO) != 0;
  DMASK_ASSIGN_OR_RETURN(
      const v1::PrecomputeProgress last,
      client->Precompute(request, [terminal](const v1::PrecomputeProgress& message) {
        if (terminal && !message.finished()) {
          std::fprintf(stderr, "\rprecompute %lld/%lld %-40.40s",
                       static_cast<long long>(message.done()),
                       static_cast<long long>(message.total()), message.model_id().c_str());
        }
      }));
  if (terminal) std::fprintf(stderr, "\n");
  Print(state.global.json,
        {{"models", last.models()},
         {"rendered", last.rendered()},
         {"reused", last.reused()},
         {"skipped", last.skipped()},
         {"cache_content_hash", last.cache_content_hash()}},
        absl::StrCat("served cache now holds ", last.models(), " models (", last.rendered(),
                     " rendered, ", last.reused(), " reused, ", last.skipped(), " skipped)\n"));
  return absl::OkStatus();
}

struct Subcommand {
  std::string name;
  std::string usage;        // its operands and main options
  std::string description;  // one line
  BoundOptions options;     // its own, beside the connection's
  std::function<absl::Status(const Args&)> run;
};

// The connection's options and the subcommand's, both bound to `State`
// (whose `global` is the connection).
template <typename State>
void BindWithConnection(Flags* flags, State* state, BindFunction<State> bind) {
  BindConnection(flags, &state->global);
  bind(flags, state);
}

template <typename State>
Subcommand Bound(std::string name, std::string usage, std::string description,
                 BindFunction<State> bind, absl::Status (*run)(const Args&, State&)) {
  Subcommand subcommand{std::move(name), std::move(usage), std::move(description),
                        DescribeBound(bind), nullptr};
  subcommand.run = [bind, run](const Args& args) {
    State state;
    Flags flags;
    BindWithConnection(&flags, &state, bind);
    DMASK_RETURN_IF_ERROR(flags.Read(args));
    return run(args, state);
  };
  return subcommand;
}

const std::vector<Subcommand>& Subcommands() {
  static const std::vector<Subcommand>* const subcommands = new std::vector<Subcommand>{
      Bound("info", "info", "server version, cache, index, grid", BindInfo, RunInfo),
      Bound("list-models", "list-models [--category C] [--page-size N]", "the served models",
            BindListModels, RunListModels),
      Bound("get-model", "get-model ID", "one model", BindGetModel, RunGetModel),
      Bound("get-dmasks", "get-dmasks ID [--bins A:E,...] [--out DIR]", "a model's D-masks",
            BindGetDMasks, RunGetDMasks),
      Bound("retrieve", "retrieve --mask PNG [--category C] [--top K] [--exact]",
            "the CAD models and views that best explain a mask", BindRetrieve, RunRetrieve),
      Bound("pose",
            "pose [--image IMG] --mask PNG [--box X,Y,W,H] [--cad ID] [--refine] [--picture PNG]",
            "azimuth and elevation by the server's pose model; without --image, from the mask "
            "alone",
            BindPose, RunPose),
      Bound("render", "render MESH [--out DIR]", "the mesh's D-mask grid, rendered by the server",
            BindRender, RunRender),
      Bound("precompute", "precompute LIBRARY... [--wait]",
            "update the served cache from server-side paths", BindPrecompute, RunPrecompute),
  };
  return *subcommands;
}

std::string ConnectionHelp() { return DescribeBound<Connection>(BindConnection).help; }

std::string Usage() {
  std::string text =
      "usage: dmask-client [--server ADDR] [--token-file F] [--tls-ca F [--tls-cert F --tls-key "
      "F]]\n"
      "                    [--deadline S] [--json] SUBCOMMAND ...   (SUBCOMMAND --help for "
      "more)\n";
  for (const Subcommand& subcommand : Subcommands()) {
    absl::StrAppend(&text, "  ", subcommand.usage, "\n      ", subcommand.description, "\n");
  }
  absl::StrAppend(&text, "Every subcommand takes:\n", ConnectionHelp());
  return text;
}

// The subcommand `argv` names: its first operand, as parsed with every
// subcommand's options (so that an option's value is not taken for it).
absl::StatusOr<const Subcommand*> FindSubcommand(const std::vector<std::string>& argv) {
  std::set<std::string> values, flags;
  for (const Subcommand& subcommand : Subcommands()) {
    values.insert(subcommand.options.value_options.begin(), subcommand.options.value_options.end());
    flags.insert(subcommand.options.flag_options.begin(), subcommand.options.flag_options.end());
  }
  const BoundOptions connection = DescribeBound<Connection>(BindConnection);
  values.insert(connection.value_options.begin(), connection.value_options.end());
  flags.insert(connection.flag_options.begin(), connection.flag_options.end());
  DMASK_ASSIGN_OR_RETURN(const Args args, Args::Parse(argv, values, flags));
  if (args.positionals().empty()) return UsageError(Usage());
  for (const Subcommand& subcommand : Subcommands()) {
    if (subcommand.name == args.positionals()[0]) return &subcommand;
  }
  return UsageError(
      absl::StrCat("unknown subcommand '", args.positionals()[0], "' (dmask-client --help)"));
}

absl::Status Run(const std::vector<std::string>& argv) {
  DMASK_ASSIGN_OR_RETURN(const Subcommand* subcommand, FindSubcommand(argv));
  const BoundOptions connection = DescribeBound<Connection>(BindConnection);
  std::set<std::string> values = connection.value_options, flags = connection.flag_options;
  values.insert(subcommand->options.value_options.begin(), subcommand->options.value_options.end());
  flags.insert(subcommand->options.flag_options.begin(), subcommand->options.flag_options.end());
  absl::StatusOr<Args> args = Args::Parse(argv, values, flags);
  if (!args.ok()) {
    return UsageError(absl::StrCat(subcommand->name, ": ", args.status().message(),
                                   " (dmask-client ", subcommand->name, " --help)"));
  }
  return subcommand->run(*args);
}

// --help alone: the usage; with a subcommand: its usage and options.
void PrintHelp(const std::vector<std::string>& argv) {
  absl::StatusOr<const Subcommand*> subcommand = FindSubcommand(argv);
  if (!subcommand.ok()) {
    std::fputs(Usage().c_str(), stdout);
    return;
  }
  std::printf("usage: dmask-client [connection options] %s\n\n%s.\n%sConnection options:\n%s",
              (*subcommand)->usage.c_str(), (*subcommand)->description.c_str(),
              (*subcommand)->options.help.c_str(), ConnectionHelp().c_str());
}

}  // namespace
}  // namespace dmask

int main(int argc, char** argv) try {
  std::vector<std::string> argv_list(argv + 1, argv + argc);
  for (auto it = argv_list.begin(); it != argv_list.end(); ++it) {
    if (*it == "--help" || *it == "-h") {
      argv_list.erase(it);
      dmask::PrintHelp(argv_list);
      return 0;
    }
  }
  const absl::Status status = dmask::Run(argv_list);
  if (status.ok()) return 0;
  std::fprintf(stderr, "dmask-client: %s\n", std::string(status.message()).c_str());
  return dmask::IsUsageError(status) ? 2 : 1;
} catch (const std::exception& error) {
  std::fprintf(stderr, "dmask-client: %s\n", error.what());
  return 1;
}
