#include "server/dmask_server.h"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/grpcpp.h>
#include <grpcpp/health_check_service_interface.h>

#include <atomic>
#include <climits>
#include <deque>
#include <functional>
#include <iostream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <thread>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/synchronization/mutex.h"
#include "cache/cache.h"
#include "cache/precompute.h"
#include "codec/image_io.h"
#include "dmask/v1/dmask.grpc.pb.h"
#include "index/exact_retrieval.h"
#include "index/fine_rerank.h"
#include "index/mask_index.h"
#include "index/query_mask.h"
#include "pose/mask_pose.h"
#include "renderer/dmask_renderer.h"
#include "renderer/library.h"
#include "renderer/mask.h"
#include "renderer/mesh_io.h"
#include "server/metrics.h"
#include "util/check.h"
#include "util/file.h"
#include "util/object_mask.h"
#include "util/status.h"

namespace dmask {
namespace {

namespace v1 = ::dmask::v1;

// What the server answers from; replaced as a whole by Reload().
struct ServingState {
  std::unique_ptr<CacheReader> cache;
  std::string index_path;
  std::unique_ptr<MaskIndex> index;  // null: exact retrieval only
  Gallery exact_gallery;             // when there is no index
  std::vector<std::string> categories;
  ViewPrior view_prior;                // empty without a camera table
  std::unique_ptr<FineReranker> fine;  // null without fine caches

  const Gallery& gallery() const { return index ? index->gallery() : exact_gallery; }
};

absl::StatusOr<std::shared_ptr<const ServingState>> LoadState(const ServerOptions& options) {
  auto state = std::make_shared<ServingState>();
  DMASK_ASSIGN_OR_RETURN(state->cache, CacheReader::Open(options.cache_path));
  std::string index_path = options.index_path;
  if (index_path.empty() && FileExists(DefaultIndexPath(options.cache_path))) {
    index_path = DefaultIndexPath(options.cache_path);
  }
  if (!index_path.empty()) {
    DMASK_ASSIGN_OR_RETURN(state->index,
                           MaskIndex::LoadForCache(index_path, *state->cache, MaskIndexOptions()));
    state->index_path = index_path;
  } else {
    DMASK_ASSIGN_OR_RETURN(
        state->exact_gallery,
        GalleryFromCache(*state->cache, TemplateMatchOptions().match_size, options.worker_threads));
  }
  std::set<std::string> categories;
  for (int64_t i = 0; i < state->cache->model_count(); ++i) {
    categories.insert(state->cache->model(i).category);
  }
  state->categories.assign(categories.begin(), categories.end());
  if (!options.view_prior_file.empty()) {
    DMASK_ASSIGN_OR_RETURN(state->view_prior, ViewPrior::Read(options.view_prior_file));
  }
  if (!options.fine_cache_paths.empty()) {
    DMASK_ASSIGN_OR_RETURN(
        state->fine,
        FineReranker::Create(state->gallery(), options.fine_cache_paths, FineRerankOptions()));
  }
  return std::shared_ptr<const ServingState>(std::move(state));
}

grpc::Status ToGrpc(const absl::Status& status) {
  if (status.ok()) return grpc::Status::OK;
  // absl's codes are gRPC's codes, number for number.
  return grpc::Status(static_cast<grpc::StatusCode>(status.code()), std::string(status.message()));
}

grpc::Status Invalid(const std::string& message) {
  return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, message);
}

// Equal-length comparison whose time does not depend on where they differ.
bool ConstantTimeEquals(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  unsigned char difference = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    difference |= static_cast<unsigned char>(a[i] ^ b[i]);
  }
  return difference == 0;
}

// One packed D-mask into a reply, in the requested encoding.
void FillMask(const uint8_t* packed, int mask_size, int azimuth, int elevation,
              v1::MaskEncoding encoding, v1::DMask* mask) {
  mask->mutable_bin()->set_azimuth(azimuth);
  mask->mutable_bin()->set_elevation(elevation);
  if (encoding == v1::PACKED) {
    mask->set_data(packed, PackedMaskBytes(mask_size));
  } else {
    // A grey 8-bit image always encodes; an empty reply would say it did not.
    const absl::StatusOr<std::vector<uint8_t>> png =
        EncodeImageBytes(".png", UnpackMask(packed, mask_size));
    if (png.ok()) mask->set_data(png->data(), png->size());
  }
}

// PACKED when unspecified; an unknown value is an error.
absl::StatusOr<v1::MaskEncoding> EncodingOf(v1::MaskEncoding encoding) {
  if (encoding == v1::MASK_ENCODING_UNSPECIFIED) return v1::PACKED;
  if (encoding != v1::PACKED && encoding != v1::PNG) {
    return absl::InvalidArgumentError(absl::StrCat("encoding: unknown value ", encoding));
  }
  return encoding;
}

// An object mask of a request at full resolution, 0 or 255; errors name `field`.
absl::StatusOr<cv::Mat1b> DecodeObjectMask(const v1::ObjectMask& mask,
                                           const QueryMaskOptions& limits,
                                           const std::string& field) {
  switch (mask.mask_case()) {
    case v1::ObjectMask::kPng: {
      DMASK_ASSIGN_OR_RETURN(const cv::Mat image,
                             DecodeImage(mask.png(), field + ".png", limits, cv::IMREAD_GRAYSCALE));
      return cv::Mat1b(image >= kObjectGreyLevel);
    }
    case v1::ObjectMask::kPacked: {
      const v1::PackedMask& packed = mask.packed();
      const int64_t pixels = static_cast<int64_t>(packed.width()) * packed.height();
      if (packed.width() < 1 || packed.height() < 1) {
        return absl::InvalidArgumentError(
            absl::StrCat(field, ".packed: width and height must be positive, got ", packed.width(),
                         "x", packed.height()));
      }
      if (pixels > limits.max_pixels) {
        return absl::ResourceExhaustedError(absl::StrCat(field, ".packed: ", packed.width(), "x",
                                                         packed.height(), " is over the limit of ",
                                                         limits.max_pixels, " pixels"));
      }
      if (static_cast<int64_t>(packed.bits().size()) != (pixels + 7) / 8) {
        return absl::InvalidArgumentError(absl::StrCat(
            field, ".packed.bits: ", packed.bits().size(), " bytes for ", packed.width(), "x",
            packed.height(), " pixels, expected ", (pixels + 7) / 8));
      }
      cv::Mat1b image(packed.height(), packed.width());
      const auto* bits = reinterpret_cast<const uint8_t*>(packed.bits().data());
      for (int64_t i = 0; i < pixels; ++i) {
        image(static_cast<int>(i / packed.width()), static_cast<int>(i % packed.width())) =
            ((bits[i >> 3] >> (7 - (i & 7))) & 1) ? 255 : 0;
      }
      return image;
    }
    default:
      return absl::InvalidArgumentError(absl::StrCat(field, ": give png or packed"));
  }
}

absl::StatusOr<std::unique_ptr<MaskPoseEstimator>> CreateMaskPose(const ServerOptions& options) {
  MaskPoseOptions mask_pose;
  mask_pose.threads = std::max(1, options.worker_threads);
  ViewPrior prior;
  if (!options.view_prior_file.empty()) {
    DMASK_ASSIGN_OR_RETURN(prior, ViewPrior::Read(options.view_prior_file));
  }
  return MaskPoseEstimator::Create(mask_pose, std::move(prior));
}

void FillHit(const RetrievalHit& hit, v1::RetrievalHit* out) {
  out->set_model_id(hit.model_id);
  out->set_instance(hit.instance);
  out->set_category(hit.category);
  out->set_azimuth_bin(hit.azimuth_bin);
  out->set_elevation_bin(hit.elevation_bin);
  out->set_score(hit.score);
}

}  // namespace

class DMaskServer::Service final : public v1::DMaskService::CallbackService {
 public:
  Service(const ServerOptions& options, std::shared_ptr<const ServingState> state,
          std::string token, std::unique_ptr<const PoseModel> pose,
          std::unique_ptr<MaskPoseEstimator> mask_pose)
      : options_(options),
        state_(std::move(state)),
        token_(std::move(token)),
        pose_(std::move(pose)),
        mask_pose_(std::move(mask_pose)) {}

  const ServerOptions& options() const { return options_; }
  const Metrics& metrics() const { return metrics_; }
  std::shared_ptr<const ServingState> state() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return state_;
  }
  void set_state(std::shared_ptr<const ServingState> state) {
    std::lock_guard<std::mutex> lock(mutex_);
    state_ = std::move(state);
  }

  grpc::ServerUnaryReactor* GetServerInfo(grpc::CallbackServerContext* context,
                                          const v1::GetServerInfoRequest* /*request*/,
                                          v1::ServerInfo* reply) override {
    return Answer(context, "GetServerInfo", [&](const ServingState& state) {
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
      if (pose_) reply->set_pose_model(pose_->model_dir());
      return grpc::Status::OK;
    });
  }

  grpc::ServerUnaryReactor* EstimatePose(grpc::CallbackServerContext* context,
                                         const v1::EstimatePoseRequest* request,
                                         v1::PoseEstimate* reply) override {
    return Answer(context, "EstimatePose", [&](const ServingState& state) {
      return Estimate(state, {request}, {reply}, "");
    });
  }

  grpc::ServerUnaryReactor* EstimatePoses(grpc::CallbackServerContext* context,
                                          const v1::EstimatePosesRequest* request,
                                          v1::EstimatePosesResponse* reply) override {
    return Answer(context, "EstimatePoses", [&](const ServingState& state) {
      if (request->queries_size() > options_.max_pose_batch) {
        return grpc::Status(
            grpc::StatusCode::RESOURCE_EXHAUSTED,
            absl::StrCat("queries: ", request->queries_size(), " are over the limit of ",
                         options_.max_pose_batch, " per call"));
      }
      std::vector<const v1::EstimatePoseRequest*> queries;
      std::vector<v1::PoseEstimate*> replies;
      for (const v1::EstimatePoseRequest& query : request->queries()) {
        queries.push_back(&query);
        replies.push_back(reply->add_estimates());
      }
      return Estimate(state, queries, replies, "queries");
    });
  }

  grpc::ServerUnaryReactor* ListModels(grpc::CallbackServerContext* context,
                                       const v1::ListModelsRequest* request,
                                       v1::ListModelsResponse* reply) override {
    return Answer(context, "ListModels", [&](const ServingState& state) {
      if (request->page_size() < 0) {
        return Invalid(absl::StrCat("page_size must not be negative, got ", request->page_size()));
      }
      const int page_size = request->page_size() == 0 ? 100 : std::min(request->page_size(), 1000);
      if (!request->category().empty() &&
          !std::binary_search(state.categories.begin(), state.categories.end(),
                              request->category())) {
        return Invalid(absl::StrCat("category: unknown '", request->category(),
                                    "'; the cache has: ", absl::StrJoin(state.categories, ", ")));
      }
      int64_t start = 0;
      if (!request->page_token().empty() && (!absl::SimpleAtoi(request->page_token(), &start) ||
                                             start < 0 || start > state.cache->model_count())) {
        return Invalid(
            absl::StrCat("page_token: '", request->page_token(), "' is not one this server gave"));
      }
      int64_t i = start;
      for (; i < state.cache->model_count() && reply->models_size() < page_size; ++i) {
        const CachedModel& model = state.cache->model(i);
        if (!request->category().empty() && model.category != request->category()) continue;
        FillModel(model, reply->add_models());
      }
      // The next page starts after the last model looked at.
      for (; i < state.cache->model_count(); ++i) {
        if (request->category().empty() || state.cache->model(i).category == request->category()) {
          reply->set_next_page_token(absl::StrCat(i));
          break;
        }
      }
      return grpc::Status::OK;
    });
  }

  grpc::ServerUnaryReactor* GetModel(grpc::CallbackServerContext* context,
                                     const v1::GetModelRequest* request,
                                     v1::Model* reply) override {
    return Answer(context, "GetModel", [&](const ServingState& state) {
      const std::optional<int64_t> model = state.cache->Find(request->id());
      metrics_.CountCacheLookup(model.has_value());
      if (!model) return NoModel(request->id(), "id");
      FillModel(state.cache->model(*model), reply);
      return grpc::Status::OK;
    });
  }

  grpc::ServerUnaryReactor* GetDMasks(grpc::CallbackServerContext* context,
                                      const v1::GetDMasksRequest* request,
                                      v1::GetDMasksResponse* reply) override {
    return Answer(context, "GetDMasks", [&](const ServingState& state) {
      const std::optional<int64_t> model = state.cache->Find(request->model_id());
      metrics_.CountCacheLookup(model.has_value());
      if (!model) return NoModel(request->model_id(), "model_id");
      const DMaskOptions& options = state.cache->options();
      const GridSpec& grid = options.grid;
      const absl::StatusOr<v1::MaskEncoding> encoding = EncodingOf(request->encoding());
      if (!encoding.ok()) return ToGrpc(encoding.status());
      std::vector<std::pair<int, int>> bins;
      for (int i = 0; i < request->bins_size(); ++i) {
        const v1::Bin& bin = request->bins(i);
        if (bin.azimuth() < 0 || bin.azimuth() >= grid.azimuth_bins) {
          return Invalid(absl::StrCat("bins[", i, "].azimuth: ", bin.azimuth(), " is outside 0..",
                                      grid.azimuth_bins - 1));
        }
        if (bin.elevation() < 0 || bin.elevation() >= grid.elevation_bins) {
          return Invalid(absl::StrCat("bins[", i, "].elevation: ", bin.elevation(),
                                      " is outside 0..", grid.elevation_bins - 1));
        }
        bins.emplace_back(bin.azimuth(), bin.elevation());
      }
      if (bins.empty()) {
        for (int a = 0; a < grid.azimuth_bins; ++a) {
          for (int e = 0; e < grid.elevation_bins; ++e) bins.emplace_back(a, e);
        }
      }
      reply->set_model_id(request->model_id());
      reply->set_mask_size(options.mask_size);
      reply->set_encoding(*encoding);
      for (const auto& [azimuth, elevation] : bins) {
        auto packed = state.cache->Mask(*model, grid.ViewIndex(azimuth, elevation));
        if (!packed.ok()) return ToGrpc(packed.status());  // damaged cache: DATA_LOSS
        FillMask(*packed, options.mask_size, azimuth, elevation, *encoding, reply->add_masks());
      }
      return grpc::Status::OK;
    });
  }

  grpc::ServerUnaryReactor* Retrieve(grpc::CallbackServerContext* context,
                                     const v1::RetrieveRequest* request,
                                     v1::RetrieveResponse* reply) override {
    return Answer(context, "Retrieve", [&](const ServingState& state) {
      QueryMaskOptions query_options;
      query_options.mask_size = state.cache->options().mask_size;
      absl::StatusOr<cv::Mat1b> image = DecodeObjectMask(request->mask(), query_options, "mask");
      if (!image.ok()) return ToGrpc(image.status());
      absl::StatusOr<std::vector<uint8_t>> query = NormalizeMask(*image, query_options);
      if (!query.ok()) {
        return Invalid(absl::StrCat(request->mask().has_packed() ? "mask.packed: " : "'mask.png': ",
                                    query.status().message()));
      }
      if (!query.ok()) return ToGrpc(query.status());
      if (request->top_k() < 0 || request->top_k() > 1000) {
        return Invalid(absl::StrCat("top_k must be in 0..1000, got ", request->top_k()));
      }
      RetrievalRequest retrieval;
      retrieval.packed_query = query->data();
      retrieval.mask_size = query_options.mask_size;
      retrieval.category = request->category();
      retrieval.top_k = request->top_k() == 0 ? 5 : request->top_k();
      if (!state.view_prior.empty()) retrieval.view_prior = &state.view_prior;
      // The category is checked by the retrieval itself (INVALID_ARGUMENT, listing the valid ones).
      if (!request->exact() && !state.index) {
        return grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                            "the server has no retrieval index: build it with dmask index build, "
                            "or ask with exact");
      }
      if (context->IsCancelled()) return grpc::Status(grpc::StatusCode::CANCELLED, "cancelled");
      const RetrieveFunction retrieve = [&](const RetrievalRequest& asked) {
        return request->exact() ? RetrieveExact(state.gallery(), asked, TemplateMatchOptions(),
                                                options_.worker_threads)
                                : state.index->Retrieve(asked);
      };
      // With fine caches, the best models reranked on them (index/fine_rerank.h).
      absl::StatusOr<RetrievalResult> result;
      std::optional<FineRerankResult> fine;
      if (state.fine) {
        // A packed mask is normalized already: its box is its own, not the
        // photograph's, so nothing says the border cut it.
        absl::StatusOr<MaskCut> cut =
            request->mask().has_packed() ? MaskCut() : CutByBorder(*image, query_options);
        if (!cut.ok()) return ToGrpc(cut.status());
        absl::StatusOr<FineRerankResult> reranked = state.fine->Retrieve(retrieval, *cut, retrieve);
        if (!reranked.ok()) return ToGrpc(reranked.status());
        fine = *std::move(reranked);
        result = fine->indexed;
      } else {
        result = retrieve(retrieval);
      }
      if (!result.ok()) return ToGrpc(result.status());
      if (context->deadline() < std::chrono::system_clock::now()) {
        return grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                            "deadline passed while retrieving");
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
    });
  }

  grpc::ServerUnaryReactor* RenderDMasks(grpc::CallbackServerContext* context,
                                         const v1::RenderDMasksRequest* request,
                                         v1::RenderDMasksResponse* reply) override {
    return Answer(context, "RenderDMasks", [&](const ServingState& state) {
      if (!options_.enable_render) {
        return grpc::Status(grpc::StatusCode::PERMISSION_DENIED,
                            "RenderDMasks is switched off on this server");
      }
      if (static_cast<int64_t>(request->mesh().size()) > options_.max_upload_bytes) {
        return grpc::Status(grpc::StatusCode::RESOURCE_EXHAUSTED,
                            absl::StrCat("mesh: ", request->mesh().size(), " bytes is over the ",
                                         options_.max_upload_bytes, "-byte upload limit"));
      }
      if (request->mesh().empty()) return Invalid("mesh: empty");
      static const std::set<std::string> kFormats = {"obj", "ply", "stl", "off", "gltf",
                                                     "glb", "fbx", "dae", "3ds"};
      const std::string format = absl::AsciiStrToLower(request->format());
      if (kFormats.count(format) == 0) {
        return Invalid(absl::StrCat("format: '", request->format(), "' is not one of ",
                                    absl::StrJoin(kFormats, ", ")));
      }
      const absl::StatusOr<v1::MaskEncoding> encoding = EncodingOf(request->encoding());
      if (!encoding.ok()) return ToGrpc(encoding.status());
      DMaskOptions options = state.cache->options();
      if (request->has_grid()) {
        options.grid.azimuth_bins = request->grid().azimuth_bins();
        options.grid.elevation_bins = request->grid().elevation_bins();
        if (options.grid.azimuth_bins < 1 || options.grid.azimuth_bins > 72 ||
            options.grid.elevation_bins < 1 || options.grid.elevation_bins > 36) {
          return Invalid(absl::StrCat("grid: ", options.grid.azimuth_bins, "x",
                                      options.grid.elevation_bins,
                                      " bins; at most 72 azimuths and 36 elevations"));
        }
      }
      if (request->mask_size() != 0) {
        if (request->mask_size() < 8 || request->mask_size() > 512) {
          return Invalid(absl::StrCat("mask_size must be in 8..512, got ", request->mask_size()));
        }
        options.mask_size = request->mask_size();
      }
      MeshImportOptions import;
      import.timeout_seconds = options_.import_timeout_seconds;
      import.max_file_bytes = static_cast<uint64_t>(options_.max_upload_bytes);
      absl::StatusOr<ImportedMesh> imported = ImportMeshFromMemory(request->mesh(), format, import);
      if (!imported.ok()) return Invalid(absl::StrCat("mesh: ", imported.status().message()));
      const LoadedModel model = FinishLoad(std::move(imported).value(), Hash128{});
      if (context->IsCancelled()) return grpc::Status(grpc::StatusCode::CANCELLED, "cancelled");
      std::vector<uint8_t> grid;
      if (absl::Status status =
              RenderDMaskGrid(model.mesh, options, options_.worker_threads, &grid);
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
    });
  }

  grpc::ServerWriteReactor<v1::PrecomputeProgress>* Precompute(
      grpc::CallbackServerContext* context, const v1::PrecomputeRequest* request) override;

  // Runs one precompute job to the end, then serves its cache; `progress`
  // gets each message. Returns the status the call ends with.
  grpc::Status RunPrecompute(const v1::PrecomputeRequest& request,
                             const std::function<void(const v1::PrecomputeProgress&)>& progress,
                             const std::atomic<bool>* cancelled);
  grpc::Status Authorize(const grpc::CallbackServerContext& context) const;
  Metrics& mutable_metrics() { return metrics_; }

 private:
  // Decodes the requests (errors name the field, under `prefix`[i] for the
  // batch form), runs the estimators and fills the replies: the two-stage
  // model for requests with an image, the mask alone (pose/mask_pose.h) for
  // requests without one.
  grpc::Status Estimate(const ServingState& state,
                        const std::vector<const v1::EstimatePoseRequest*>& requests,
                        const std::vector<v1::PoseEstimate*>& replies, const std::string& prefix) {
    QueryMaskOptions limits;
    std::vector<PoseQuery> queries;  // with an image
    std::vector<MaskPoseQuery> mask_queries;
    std::vector<size_t> query_request, mask_query_request;  // index into requests
    std::vector<v1::MaskEncoding> encodings;
    for (size_t i = 0; i < requests.size(); ++i) {
      const v1::EstimatePoseRequest& request = *requests[i];
      const std::string field = prefix.empty() ? "" : absl::StrCat(prefix, "[", i, "].");
      absl::StatusOr<v1::MaskEncoding> encoding = EncodingOf(request.dmask_encoding());
      if (!encoding.ok())
        return Invalid(absl::StrCat(field, "dmask_", encoding.status().message()));
      encodings.push_back(*encoding);
      absl::StatusOr<cv::Mat1b> mask = DecodeObjectMask(request.mask(), limits, field + "mask");
      if (!mask.ok()) return ToGrpc(mask.status());
      if (request.image().empty()) {
        if (request.has_box()) {
          return Invalid(absl::StrCat(field,
                                      "box: only with an image (a pose from the mask "
                                      "alone takes the mask's own box)"));
        }
        MaskPoseQuery query;
        query.mask = *mask;
        query.category = request.category();
        query.cad_id = request.cad_id();
        query.refine = request.refine();
        mask_queries.push_back(std::move(query));
        mask_query_request.push_back(i);
        continue;
      }
      if (!pose_) {
        return grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                            absl::StrCat(field,
                                         "image: this server has no pose model (start it with "
                                         "dmask serve --model DIR); send no image for a pose "
                                         "from the mask alone"));
      }
      PoseQuery query;
      absl::StatusOr<cv::Mat> image =
          DecodeImage(request.image(), field + "image", limits, cv::IMREAD_COLOR);
      if (!image.ok()) return ToGrpc(image.status());
      query.image = *image;
      query.mask = *mask;
      if (request.has_box()) {
        query.box = cv::Rect2d(request.box().x(), request.box().y(), request.box().width(),
                               request.box().height());
        if (!(query.box.width > 0 && query.box.height > 0)) {
          return Invalid(absl::StrCat(field, "box: width and height must be positive numbers"));
        }
      }
      query.category = request.category();
      query.cad_id = request.cad_id();
      query.refine = request.refine();
      queries.push_back(std::move(query));
      query_request.push_back(i);
    }
    const RetrieveFunction retrieve = [&](const RetrievalRequest& retrieval) {
      return state.index ? state.index->Retrieve(retrieval)
                         : RetrieveExact(state.gallery(), retrieval, TemplateMatchOptions(),
                                         options_.worker_threads);
    };
    // An estimator's errors say "query N: ..." in its own numbering: name the
    // request instead (queries[i] in a batch, nothing for a single one).
    auto failed = [&](const absl::Status& status, const std::vector<size_t>& numbering) {
      std::string message(status.message());
      for (size_t q = 0; q < numbering.size(); ++q) {
        const std::string own = absl::StrCat("query ", q, ": ");
        if (!absl::StartsWith(message, own)) continue;
        const std::string rest = message.substr(own.size());
        message = prefix.empty() ? rest : absl::StrCat(prefix, "[", numbering[q], "]: ", rest);
        break;
      }
      return ToGrpc(absl::Status(status.code(), message));
    };
    const int mask_size = state.cache->options().mask_size;
    auto fill_common = [&](size_t i, const std::string& cad_id, int azimuth_bin, int elevation_bin,
                           bool refined, const RefinedPose& refined_pose) -> grpc::Status {
      v1::PoseEstimate* reply = replies[i];
      reply->mutable_bin()->set_azimuth(azimuth_bin);
      reply->mutable_bin()->set_elevation(elevation_bin);
      const GridSpec& grid = state.cache->options().grid;
      reply->set_azimuth_deg(grid.AzimuthCenter(azimuth_bin));
      reply->set_elevation_deg(grid.ElevationCenter(elevation_bin));
      reply->set_cad_id(cad_id);
      reply->set_instance(Pix3dInstanceOf(cad_id));
      reply->set_mask_size(mask_size);
      absl::StatusOr<const uint8_t*> dmask =
          state.cache->Mask(*state.cache->Find(cad_id), grid.ViewIndex(azimuth_bin, elevation_bin));
      if (!dmask.ok()) return ToGrpc(dmask.status());
      FillMask(*dmask, mask_size, azimuth_bin, elevation_bin, encodings[i], reply->mutable_dmask());
      if (refined) {
        v1::ContinuousPose* out = reply->mutable_refined();
        out->set_azimuth_deg(refined_pose.angles.azimuth_deg);
        out->set_elevation_deg(refined_pose.angles.elevation_deg);
        out->set_inplane_deg(refined_pose.angles.inplane_deg);
        out->set_iou(static_cast<float>(refined_pose.iou));
      }
      return grpc::Status::OK;
    };

    if (!queries.empty()) {
      absl::StatusOr<std::vector<PoseAnswer>> answers =
          pose_->Estimate(queries, *state.cache, retrieve);
      if (!answers.ok()) return failed(answers.status(), query_request);
      for (size_t q = 0; q < answers->size(); ++q) {
        const PoseAnswer& answer = (*answers)[q];
        const size_t i = query_request[q];
        v1::PoseEstimate* reply = replies[i];
        reply->set_method("two-stage");
        for (const double p : answer.azimuth_probabilities) reply->add_azimuth_probabilities(p);
        for (const double p : answer.elevation_probabilities) reply->add_elevation_probabilities(p);
        for (const PoseCandidate& candidate : answer.candidates) {
          v1::PoseCandidate* out = reply->add_candidates();
          out->set_azimuth_bin(candidate.azimuth_bin);
          out->set_probability(static_cast<float>(candidate.probability));
          out->set_score(static_cast<float>(candidate.score));
        }
        reply->set_category(answer.category);
        reply->set_cad_retrieved(answer.cad_retrieved);
        reply->set_retrieval_score(static_cast<float>(answer.retrieval_score));
        grpc::Status filled =
            fill_common(i, answer.cad_id, answer.azimuth_bin, answer.elevation_bin, answer.refined,
                        answer.refined_pose);
        if (!filled.ok()) return filled;
      }
    }
    if (!mask_queries.empty()) {
      absl::StatusOr<std::vector<MaskPoseAnswer>> answers =
          mask_pose_->Estimate(mask_queries, *state.cache, retrieve);
      if (!answers.ok()) return failed(answers.status(), mask_query_request);
      for (size_t q = 0; q < answers->size(); ++q) {
        const MaskPoseAnswer& answer = (*answers)[q];
        const size_t i = mask_query_request[q];
        v1::PoseEstimate* reply = replies[i];
        reply->set_method("mask");
        reply->set_category(answer.category);
        reply->set_cad_retrieved(answer.cad_retrieved);
        reply->set_retrieval_score(answer.score);
        for (const MaskPoseAnswer::Candidate& candidate : answer.ranked) {
          v1::RankedModel* out = reply->add_ranked();
          out->set_cad_id(candidate.cad_id);
          out->set_instance(candidate.instance);
          out->set_iou(static_cast<float>(candidate.iou));
          out->set_fit(static_cast<float>(candidate.fit));
        }
        grpc::Status filled =
            fill_common(i, answer.cad_id, answer.azimuth_bin, answer.elevation_bin, answer.refined,
                        answer.refined_pose);
        if (!filled.ok()) return filled;
      }
    }
    return grpc::Status::OK;
  }

  template <typename Body>
  grpc::ServerUnaryReactor* Answer(grpc::CallbackServerContext* context, const char* method,
                                   const Body& body) {
    const auto start = std::chrono::steady_clock::now();
    grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
    grpc::Status status = Authorize(*context);
    if (status.ok()) {
      const std::shared_ptr<const ServingState> serving = state();
      status = body(*serving);
    }
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    metrics_.Record(method, status.error_code(), seconds);
    if (options_.log_requests) {
      // One line per call; messages are escaped by the JSON encoder.
      std::cerr << nlohmann::json({{"method", method},
                                   {"code", static_cast<int>(status.error_code())},
                                   {"ms", seconds * 1000},
                                   {"peer", context->peer()},
                                   {"error", status.error_message()}})
                       .dump()
                << "\n";
    }
    reactor->Finish(status);
    return reactor;
  }

  static grpc::Status NoModel(const std::string& id, const std::string& field) {
    return grpc::Status(grpc::StatusCode::NOT_FOUND,
                        absl::StrCat(field, ": the cache has no model '", id, "'"));
  }

  static void FillModel(const CachedModel& model, v1::Model* out) {
    out->set_id(model.id);
    out->set_category(model.category);
    out->set_name(model.name);
    out->set_triangles(model.stats.triangles);
  }

  const ServerOptions options_;
  Metrics metrics_;
  mutable std::mutex mutex_;
  std::shared_ptr<const ServingState> state_;
  const std::string token_;
  const std::unique_ptr<const PoseModel> pose_;  // null: no pose model
  const std::unique_ptr<MaskPoseEstimator> mask_pose_;
  std::mutex precompute_mutex_;  // one job at a time
};

grpc::Status DMaskServer::Service::Authorize(const grpc::CallbackServerContext& context) const {
  if (token_.empty()) return grpc::Status::OK;
  const auto& metadata = context.client_metadata();
  const auto found = metadata.find("authorization");
  if (found == metadata.end()) {
    return grpc::Status(grpc::StatusCode::UNAUTHENTICATED,
                        "missing 'authorization: Bearer <token>' metadata");
  }
  const std::string value(found->second.data(), found->second.size());
  const std::string prefix = "Bearer ";
  if (value.compare(0, prefix.size(), prefix) != 0 ||
      !ConstantTimeEquals(value.substr(prefix.size()), token_)) {
    return grpc::Status(grpc::StatusCode::UNAUTHENTICATED, "wrong bearer token");
  }
  return grpc::Status::OK;
}

namespace {

// `path` resolved, when it lies under one of `roots` (no "..", no symlink
// out of them).
// Whether `path` resolves to a place under one of `roots`.
bool UnderRoots(const std::string& path, const std::vector<std::string>& roots) {
  char resolved[PATH_MAX];
  if (realpath(path.c_str(), resolved) == nullptr) return false;
  const std::string target = resolved;
  for (const std::string& root : roots) {
    char resolved_root[PATH_MAX];
    if (realpath(root.c_str(), resolved_root) == nullptr) continue;
    const std::string prefix = resolved_root;
    if (target == prefix || absl::StartsWith(target, prefix + "/")) return true;
  }
  return false;
}

absl::StatusOr<std::string> ResolveLibrary(const std::string& path,
                                           const std::vector<std::string>& roots) {
  for (const absl::string_view part : absl::StrSplit(path, '/')) {
    if (part == "..") {
      return absl::PermissionDeniedError(absl::StrCat("libraries: '", path, "' holds '..'"));
    }
  }
  char resolved[PATH_MAX];
  if (realpath(path.c_str(), resolved) == nullptr) {
    return absl::NotFoundError(absl::StrCat("libraries: no '", path, "' on the server"));
  }
  if (!UnderRoots(resolved, roots)) {
    return absl::PermissionDeniedError(
        absl::StrCat("libraries: '", path, "' is outside the server's library roots"));
  }
  // A folder may link out of the roots: every model's file must be inside.
  DMASK_ASSIGN_OR_RETURN(auto library, Library::Open(resolved, LibraryOptions()));
  for (const ModelSource& source : library->models()) {
    const std::string file =
        source.source_path.substr(0, source.source_path.find(".sh3f:") == std::string::npos
                                         ? std::string::npos
                                         : source.source_path.find(".sh3f:") + 5);
    if (!UnderRoots(file, roots)) {
      return absl::PermissionDeniedError(absl::StrCat("libraries: '", path, "' reaches '",
                                                      source.source_path,
                                                      "', outside the server's library roots"));
    }
  }
  return std::string(resolved);
}

// Streams a precompute job's progress: the job runs on its own thread and
// queues messages; they are written one at a time.
class PrecomputeReactor : public grpc::ServerWriteReactor<v1::PrecomputeProgress> {
 public:
  PrecomputeReactor(DMaskServer::Service* service, grpc::CallbackServerContext* context,
                    const v1::PrecomputeRequest& request)
      : service_(service), start_(std::chrono::steady_clock::now()) {
    grpc::Status authorized = service->Authorize(*context);
    if (!authorized.ok()) {
      Complete(authorized);
      return;
    }
    job_ = std::thread([this, request] {
      const grpc::Status status = service_->RunPrecompute(
          request,
          [this](const v1::PrecomputeProgress& message) {
            std::lock_guard<std::mutex> lock(mutex_);
            queue_.push_back(message);
            WriteNextLocked();
          },
          &cancelled_);
      Complete(status);
    });
  }

  void OnWriteDone(bool /*ok*/) override {
    std::lock_guard<std::mutex> lock(mutex_);
    writing_ = false;
    WriteNextLocked();
  }

  // The caller went away (or its deadline passed): stop before the next model.
  void OnCancel() override { cancelled_ = true; }

  void OnDone() override {
    if (job_.joinable()) job_.join();
    delete this;
  }

 private:
  void Complete(const grpc::Status& status) {
    std::lock_guard<std::mutex> lock(mutex_);
    final_status_ = status;
    service_->mutable_metrics().Record(
        "Precompute", status.error_code(),
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count());
    WriteNextLocked();
  }

  void WriteNextLocked() {
    if (writing_ || finished_) return;
    if (!queue_.empty()) {
      current_ = std::move(queue_.front());
      queue_.pop_front();
      writing_ = true;
      StartWrite(&current_);
    } else if (final_status_) {
      finished_ = true;
      Finish(*final_status_);
    }
  }

  DMaskServer::Service* service_;
  const std::chrono::steady_clock::time_point start_;
  std::mutex mutex_;
  std::deque<v1::PrecomputeProgress> queue_;
  v1::PrecomputeProgress current_;
  bool writing_ = false;
  bool finished_ = false;
  std::optional<grpc::Status> final_status_;
  std::atomic<bool> cancelled_{false};
  std::thread job_;
};

}  // namespace

grpc::ServerWriteReactor<v1::PrecomputeProgress>* DMaskServer::Service::Precompute(
    grpc::CallbackServerContext* context, const v1::PrecomputeRequest* request) {
  return new PrecomputeReactor(this, context, *request);
}

grpc::Status DMaskServer::Service::RunPrecompute(
    const v1::PrecomputeRequest& request,
    const std::function<void(const v1::PrecomputeProgress&)>& progress,
    const std::atomic<bool>* cancelled) {
  if (options_.library_roots.empty()) {
    return grpc::Status(grpc::StatusCode::PERMISSION_DENIED,
                        "Precompute is switched off on this server (no library roots)");
  }
  if (request.libraries().empty()) return Invalid("libraries: give at least one");
  std::vector<std::string> libraries;
  for (const std::string& library : request.libraries()) {
    absl::StatusOr<std::string> resolved = ResolveLibrary(library, options_.library_roots);
    if (!resolved.ok()) return ToGrpc(resolved.status());
    libraries.push_back(*resolved);
  }
  std::unique_lock<std::mutex> job(precompute_mutex_, std::defer_lock);
  if (request.wait()) {
    job.lock();
  } else if (!job.try_lock()) {
    return grpc::Status(grpc::StatusCode::ABORTED,
                        "another Precompute is running on this cache; ask with wait");
  }
  const std::shared_ptr<const ServingState> current = state();
  PrecomputeOptions precompute;
  precompute.dmask = current->cache->options();
  precompute.jobs = options_.worker_threads;
  precompute.progress = false;
  precompute.cancelled = cancelled;
  precompute.on_model_done = [&progress](int64_t done, int64_t total, const std::string& id) {
    v1::PrecomputeProgress message;
    message.set_done(done);
    message.set_total(total);
    message.set_model_id(id);
    progress(message);
  };
  absl::StatusOr<PrecomputeSummary> summary =
      dmask::Precompute(libraries, options_.cache_path, precompute);
  if (!summary.ok()) return ToGrpc(summary.status());
  // The index of the new cache, then serve both.
  const std::string index_path =
      options_.index_path.empty() ? DefaultIndexPath(options_.cache_path) : options_.index_path;
  absl::Status indexed = [&]() -> absl::Status {
    DMASK_ASSIGN_OR_RETURN(auto cache, CacheReader::Open(options_.cache_path));
    DMASK_ASSIGN_OR_RETURN(
        Gallery gallery,
        GalleryFromCache(*cache, TemplateMatchOptions().match_size, options_.worker_threads));
    DMASK_ASSIGN_OR_RETURN(auto index, MaskIndex::Create(std::move(gallery), MaskIndexOptions(),
                                                         options_.worker_threads));
    return index->Save(index_path);
  }();
  if (!indexed.ok()) return ToGrpc(indexed);
  ServerOptions reload = options_;
  reload.index_path = index_path;
  absl::StatusOr<std::shared_ptr<const ServingState>> loaded = LoadState(reload);
  if (!loaded.ok()) return ToGrpc(loaded.status());
  set_state(*loaded);
  v1::PrecomputeProgress last;
  last.set_finished(true);
  last.set_done(summary->models + static_cast<int64_t>(summary->skipped.size()));
  last.set_total(last.done());
  last.set_models(summary->models);
  last.set_rendered(summary->rendered);
  last.set_reused(summary->reused);
  last.set_skipped(static_cast<int64_t>(summary->skipped.size()));
  last.set_cache_content_hash(summary->content_hash);
  progress(last);
  return grpc::Status::OK;
}

absl::Status ServerOptions::Check() const {
  if (cache_path.empty()) return absl::InvalidArgumentError("the server needs a cache");
  if (max_message_bytes < 1024) {
    return absl::InvalidArgumentError("max_message_bytes must be at least 1024");
  }
  if (worker_threads < 1) return absl::InvalidArgumentError("worker_threads must be positive");
  if (tls_cert_file.empty() != tls_key_file.empty()) {
    return absl::InvalidArgumentError("TLS needs both a certificate and its key");
  }
  if (!client_ca_file.empty() && tls_cert_file.empty()) {
    return absl::InvalidArgumentError("client certificates need TLS (a certificate and key)");
  }
  if (!insecure && token_file.empty() && tls_cert_file.empty() && !IsLoopbackAddress(listen)) {
    return absl::InvalidArgumentError(
        absl::StrCat("refusing to listen on '", listen,
                     "' without TLS or a token: give --tls-cert/--tls-key or --token-file, "
                     "listen on loopback, or say --insecure"));
  }
  return absl::OkStatus();
}

bool IsLoopbackAddress(const std::string& address) {
  const size_t colon = address.rfind(':');
  std::string host = address.substr(0, colon);
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']') {
    host = host.substr(1, host.size() - 2);
  }
  return host == "localhost" || host == "::1" || absl::StartsWith(host, "127.");
}

DMaskServer::~DMaskServer() {
  if (server_) Shutdown(0);
}

absl::StatusOr<std::unique_ptr<DMaskServer>> DMaskServer::Start(
    const ServerOptions& options, std::unique_ptr<const PoseModel> pose) {
  DMASK_RETURN_IF_ERROR(options.Check());
  std::string token;
  if (!options.token_file.empty()) {
    DMASK_ASSIGN_OR_RETURN(token, ReadFile(options.token_file, 1 << 16));
    token = std::string(absl::StripAsciiWhitespace(token));
    if (token.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat("token file '", options.token_file, "' is empty"));
    }
  }
  DMASK_ASSIGN_OR_RETURN(std::shared_ptr<const ServingState> state, LoadState(options));
  // Debian's abseil checks every absl::Mutex (gRPC's included) for lock-order
  // cycles, a few per cent of a busy server's time: not in production.
  absl::SetMutexDeadlockDetectionMode(absl::OnDeadlockCycle::kIgnore);
  auto server = std::unique_ptr<DMaskServer>(new DMaskServer());
  DMASK_ASSIGN_OR_RETURN(std::unique_ptr<MaskPoseEstimator> mask_pose, CreateMaskPose(options));
  server->service_ = std::make_unique<Service>(options, std::move(state), std::move(token),
                                               std::move(pose), std::move(mask_pose));
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  std::shared_ptr<grpc::ServerCredentials> credentials = grpc::InsecureServerCredentials();
  if (!options.tls_cert_file.empty()) {
    grpc::SslServerCredentialsOptions tls(
        options.client_ca_file.empty()
            ? GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE
            : GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY);
    grpc::SslServerCredentialsOptions::PemKeyCertPair pair;
    DMASK_ASSIGN_OR_RETURN(pair.private_key, ReadFile(options.tls_key_file, 1 << 20));
    DMASK_ASSIGN_OR_RETURN(pair.cert_chain, ReadFile(options.tls_cert_file, 1 << 20));
    tls.pem_key_cert_pairs.push_back(pair);
    if (!options.client_ca_file.empty()) {
      DMASK_ASSIGN_OR_RETURN(tls.pem_root_certs, ReadFile(options.client_ca_file, 1 << 20));
    }
    credentials = grpc::SslServerCredentials(tls);
  }
  grpc::ServerBuilder builder;
  builder.AddListeningPort(options.listen, credentials, &server->port_);
  builder.SetMaxReceiveMessageSize(options.max_message_bytes);
  builder.SetMaxSendMessageSize(options.max_message_bytes);
  builder.RegisterService(server->service_.get());
  server->server_ = builder.BuildAndStart();
  if (!server->server_ || server->port_ == 0) {
    return absl::UnavailableError(absl::StrCat("cannot listen on '", options.listen, "'"));
  }
  server->server_->GetHealthCheckService()->SetServingStatus(true);
  if (!options.metrics_listen.empty()) {
    DMASK_ASSIGN_OR_RETURN(
        server->metrics_server_,
        MetricsHttpServer::Start(options.metrics_listen, &server->service_->metrics()));
  }
  return server;
}

absl::Status DMaskServer::Reload() {
  // A failed load keeps the old state serving.
  DMASK_ASSIGN_OR_RETURN(std::shared_ptr<const ServingState> state, LoadState(service_->options()));
  service_->set_state(std::move(state));
  return absl::OkStatus();
}

void DMaskServer::Shutdown(double grace_seconds) {
  if (!server_) return;
  server_->GetHealthCheckService()->SetServingStatus(false);
  server_->Shutdown(std::chrono::system_clock::now() +
                    std::chrono::milliseconds(static_cast<int64_t>(grace_seconds * 1000)));
}

int DMaskServer::metrics_port() const { return metrics_server_ ? metrics_server_->port() : 0; }

void DMaskServer::Wait() {
  if (server_) server_->Wait();
}

}  // namespace dmask
