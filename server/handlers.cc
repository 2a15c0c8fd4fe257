#include "server/handlers.h"

#include <algorithm>
#include <chrono>
#include <optional>
#include <set>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "index/exact_retrieval.h"
#include "index/fine_rerank.h"
#include "index/query_mask.h"
#include "index/template_matcher.h"
#include "renderer/dmask_renderer.h"
#include "renderer/library.h"
#include "renderer/mask.h"
#include "renderer/mesh_io.h"
#include "server/wire.h"

namespace dmask {

grpc::Status AnswerGetServerInfo(const Call& call, const PoseModel* pose, v1::ServerInfo* reply) {
  const ServingState& state = call.state;
  reply->set_version(DMASK_VERSION);
  reply->set_cache_path(state.cache->path());
  reply->set_cache_content_hash(state.cache->content_hash().ToHex());
  reply->set_index_path(state.index_path);
  if (state.index) reply->set_index_source_hash(state.index->gallery().source.ToHex());
  reply->mutable_grid()->set_azimuth_bins(state.cache->options().grid.azimuth_bins);
  reply->mutable_grid()->set_elevation_bins(state.cache->options().grid.elevation_bins);
  reply->set_mask_size(state.cache->options().mask_size);
  reply->set_model_count(state.cache->model_count());
  for (const std::string& category : state.categories) reply->add_categories(category);
  if (pose != nullptr) reply->set_pose_model(pose->model_dir());
  return grpc::Status::OK;
}

grpc::Status AnswerListModels(const Call& call, const v1::ListModelsRequest& request,
                              v1::ListModelsResponse* reply) {
  const ServingState& state = call.state;
  if (request.page_size() < 0) {
    return Invalid(absl::StrCat("page_size must not be negative, got ", request.page_size()));
  }
  const int page_size = request.page_size() == 0 ? 100 : std::min(request.page_size(), 1000);
  if (!request.category().empty() &&
      !std::binary_search(state.categories.begin(), state.categories.end(), request.category())) {
    return Invalid(absl::StrCat("category: unknown '", request.category(),
                                "'; the cache has: ", absl::StrJoin(state.categories, ", ")));
  }
  int64_t start = 0;
  if (!request.page_token().empty() && (!absl::SimpleAtoi(request.page_token(), &start) ||
                                        start < 0 || start > state.cache->model_count())) {
    return Invalid(
        absl::StrCat("page_token: '", request.page_token(), "' is not one this server gave"));
  }
  int64_t i = start;
  for (; i < state.cache->model_count() && reply->models_size() < page_size; ++i) {
    const CachedModel& model = state.cache->model(i);
    if (!request.category().empty() && model.category != request.category()) continue;
    FillModel(model, reply->add_models());
  }
  // The next page starts after the last model looked at.
  for (; i < state.cache->model_count(); ++i) {
    if (request.category().empty() || state.cache->model(i).category == request.category()) {
      reply->set_next_page_token(absl::StrCat(i));
      break;
    }
  }
  return grpc::Status::OK;
}

grpc::Status AnswerGetModel(const Call& call, const v1::GetModelRequest& request,
                            v1::Model* reply) {
  const ServingState& state = call.state;
  const std::optional<int64_t> model = state.cache->Find(request.id());
  call.metrics.CountCacheLookup(model.has_value());
  if (!model) return NoModel(request.id(), "id");
  FillModel(state.cache->model(*model), reply);
  return grpc::Status::OK;
}

grpc::Status AnswerGetDMasks(const Call& call, const v1::GetDMasksRequest& request,
                             v1::GetDMasksResponse* reply) {
  const ServingState& state = call.state;
  const std::optional<int64_t> model = state.cache->Find(request.model_id());
  call.metrics.CountCacheLookup(model.has_value());
  if (!model) return NoModel(request.model_id(), "model_id");
  const DMaskOptions& options = state.cache->options();
  const GridSpec& grid = options.grid;
  const absl::StatusOr<v1::MaskEncoding> encoding = EncodingOf(request.encoding());
  if (!encoding.ok()) return ToGrpc(encoding.status());
  std::vector<std::pair<int, int>> bins;
  for (int i = 0; i < request.bins_size(); ++i) {
    const v1::Bin& bin = request.bins(i);
    if (bin.azimuth() < 0 || bin.azimuth() >= grid.azimuth_bins) {
      return Invalid(absl::StrCat("bins[", i, "].azimuth: ", bin.azimuth(), " is outside 0..",
                                  grid.azimuth_bins - 1));
    }
    if (bin.elevation() < 0 || bin.elevation() >= grid.elevation_bins) {
      return Invalid(absl::StrCat("bins[", i, "].elevation: ", bin.elevation(), " is outside 0..",
                                  grid.elevation_bins - 1));
    }
    bins.emplace_back(bin.azimuth(), bin.elevation());
  }
  if (bins.empty()) {
    for (int a = 0; a < grid.azimuth_bins; ++a) {
      for (int e = 0; e < grid.elevation_bins; ++e) bins.emplace_back(a, e);
    }
  }
  reply->set_model_id(request.model_id());
  reply->set_mask_size(options.mask_size);
  reply->set_encoding(*encoding);
  for (const auto& [azimuth, elevation] : bins) {
    auto packed = state.cache->Mask(*model, grid.ViewIndex(azimuth, elevation));
    if (!packed.ok()) return ToGrpc(packed.status());  // damaged cache: DATA_LOSS
    FillMask(*packed, options.mask_size, azimuth, elevation, *encoding, reply->add_masks());
  }
  return grpc::Status::OK;
}

grpc::Status AnswerRetrieve(const Call& call, const v1::RetrieveRequest& request,
                            v1::RetrieveResponse* reply) {
  const ServingState& state = call.state;
  QueryMaskOptions query_options;
  query_options.mask_size = state.cache->options().mask_size;
  absl::StatusOr<cv::Mat1b> image = DecodeObjectMask(request.mask(), query_options, "mask");
  if (!image.ok()) return ToGrpc(image.status());
  absl::StatusOr<std::vector<uint8_t>> query = NormalizeMask(*image, query_options);
  if (!query.ok()) {
    return Invalid(absl::StrCat(request.mask().has_packed() ? "mask.packed: " : "'mask.png': ",
                                query.status().message()));
  }
  if (request.top_k() < 0 || request.top_k() > 1000) {
    return Invalid(absl::StrCat("top_k must be in 0..1000, got ", request.top_k()));
  }
  RetrievalRequest retrieval;
  retrieval.packed_query = query->data();
  retrieval.mask_size = query_options.mask_size;
  retrieval.category = request.category();
  retrieval.top_k = request.top_k() == 0 ? 5 : request.top_k();
  if (!state.view_prior.empty()) retrieval.view_prior = &state.view_prior;
  // The category is checked by the retrieval itself (INVALID_ARGUMENT, listing the valid ones).
  if (!request.exact() && !state.index) {
    return grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                        "the server has no retrieval index: build it with dmask index build, "
                        "or ask with exact");
  }
  if (call.context.IsCancelled()) return grpc::Status(grpc::StatusCode::CANCELLED, "cancelled");
  const RetrieveFunction retrieve = [&](const RetrievalRequest& asked) {
    return request.exact() ? RetrieveExact(state.gallery(), asked, TemplateMatchOptions(),
                                           call.options.worker_threads)
                           : state.index->Retrieve(asked);
  };
  // With fine caches, the best models reranked on them (index/fine_rerank.h).
  absl::StatusOr<RetrievalResult> result;
  std::optional<FineRerankResult> fine;
  if (state.fine) {
    // A packed mask is normalized already: its box is its own, not the
    // photograph's, so nothing says the border cut it.
    absl::StatusOr<MaskCut> cut =
        request.mask().has_packed() ? MaskCut() : CutByBorder(*image, query_options);
    if (!cut.ok()) return ToGrpc(cut.status());
    absl::StatusOr<FineRerankResult> reranked = state.fine->Retrieve(retrieval, *cut, retrieve);
    if (!reranked.ok()) return ToGrpc(reranked.status());
    fine = *std::move(reranked);
    result = fine->indexed;
  } else {
    result = retrieve(retrieval);
  }
  if (!result.ok()) return ToGrpc(result.status());
  if (call.context.deadline() < std::chrono::system_clock::now()) {
    return grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED, "deadline passed while retrieving");
  }
  for (const RetrievalHit& hit : result->hits) FillHit(hit, reply->add_hits());
  for (const RetrievalHit& hit : fine ? fine->models : result->per_model) {
    FillHit(hit, reply->add_models());
  }
  if (!fine) return grpc::Status::OK;
  for (size_t i = 0; i < fine->views.size(); ++i) {
    const FineView& view = fine->views[i];
    v1::FineView* out = reply->add_fine();
    out->set_model_id(fine->models[i].model_id);
    out->set_azimuth_deg(view.azimuth_deg);
    out->set_elevation_deg(view.elevation_deg);
    out->set_distance(view.distance);
    out->set_iou(view.iou);
    out->set_fit(view.fit);
  }
  return grpc::Status::OK;
}

grpc::Status AnswerRenderDMasks(const Call& call, const v1::RenderDMasksRequest& request,
                                v1::RenderDMasksResponse* reply) {
  const ServingState& state = call.state;
  if (!call.options.enable_render) {
    return grpc::Status(grpc::StatusCode::PERMISSION_DENIED,
                        "RenderDMasks is switched off on this server");
  }
  if (static_cast<int64_t>(request.mesh().size()) > call.options.max_upload_bytes) {
    return grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                        absl::StrCat("mesh: ", request.mesh().size(), " bytes is over the ",
                                     call.options.max_upload_bytes, "-byte upload limit"));
  }
  if (request.mesh().empty()) return Invalid("mesh: empty");
  static const std::set<std::string> kFormats = {"obj", "ply", "stl", "off", "gltf",
                                                 "glb", "fbx", "dae", "3ds"};
  const std::string format = absl::AsciiStrToLower(request.format());
  if (kFormats.count(format) == 0) {
    return Invalid(absl::StrCat("format: '", request.format(), "' is not one of ",
                                absl::StrJoin(kFormats, ", ")));
  }
  const absl::StatusOr<v1::MaskEncoding> encoding = EncodingOf(request.encoding());
  if (!encoding.ok()) return ToGrpc(encoding.status());
  DMaskOptions options = state.cache->options();
  if (request.has_grid()) {
    options.grid.azimuth_bins = request.grid().azimuth_bins();
    options.grid.elevation_bins = request.grid().elevation_bins();
    if (options.grid.azimuth_bins < 1 || options.grid.azimuth_bins > 72 ||
        options.grid.elevation_bins < 1 || options.grid.elevation_bins > 36) {
      return Invalid(absl::StrCat("grid: ", options.grid.azimuth_bins, "x",
                                  options.grid.elevation_bins,
                                  " bins; at most 72 azimuths and 36 elevations"));
    }
  }
  if (request.mask_size() != 0) {
    if (request.mask_size() < 8 || request.mask_size() > 512) {
      return Invalid(absl::StrCat("mask_size must be in 8..512, got ", request.mask_size()));
    }
    options.mask_size = request.mask_size();
  }
  MeshImportOptions import;
  import.timeout_seconds = call.options.import_timeout_seconds;
  import.max_file_bytes = static_cast<uint64_t>(call.options.max_upload_bytes);
  absl::StatusOr<ImportedMesh> imported = ImportMeshFromMemory(request.mesh(), format, import);
  if (!imported.ok()) return Invalid(absl::StrCat("mesh: ", imported.status().message()));
  const LoadedModel model = FinishLoad(std::move(imported).value(), Hash128{});
  if (call.context.IsCancelled()) return grpc::Status(grpc::StatusCode::CANCELLED, "cancelled");
  std::vector<uint8_t> grid;
  if (absl::Status status =
          RenderDMaskGrid(model.mesh, options, call.options.worker_threads, &grid);
      !status.ok()) {
    return Invalid(absl::StrCat("mesh: ", status.message()));
  }
  reply->set_mask_size(options.mask_size);
  reply->set_encoding(*encoding);
  reply->set_triangles(model.stats.triangles);
  for (int a = 0; a < options.grid.azimuth_bins; ++a) {
    for (int e = 0; e < options.grid.elevation_bins; ++e) {
      const size_t view = static_cast<size_t>(options.grid.ViewIndex(a, e));
      FillMask(grid.data() + options.mask_bytes() * view, options.mask_size, a, e, *encoding,
               reply->add_masks());
    }
  }
  return grpc::Status::OK;
}

}  // namespace dmask
