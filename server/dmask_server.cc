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
#include <thread>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/synchronization/mutex.h"
#include "cache/cache.h"
#include "cache/precompute.h"
#include "dmask/v1/dmask.grpc.pb.h"
#include "index/mask_index.h"
#include "pose/mask_pose.h"
#include "renderer/library.h"
#include "server/handlers.h"
#include "server/metrics.h"
#include "server/serving_state.h"
#include "server/wire.h"
#include "util/check.h"
#include "util/file.h"
#include "util/status.h"

namespace dmask {
namespace {

namespace v1 = ::dmask::v1;

// Equal-length comparison whose time does not depend on where they differ.
bool ConstantTimeEquals(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  unsigned char difference = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    difference |= static_cast<unsigned char>(a[i] ^ b[i]);
  }
  return difference == 0;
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
    return Answer(context, "GetServerInfo",
                  [&](const Call& call) { return AnswerGetServerInfo(call, pose_.get(), reply); });
  }

  grpc::ServerUnaryReactor* EstimatePose(grpc::CallbackServerContext* context,
                                         const v1::EstimatePoseRequest* request,
                                         v1::PoseEstimate* reply) override {
    return Answer(context, "EstimatePose", [&](const Call& call) {
      return AnswerPoses(call, pose_.get(), *mask_pose_, {request}, {reply}, "");
    });
  }

  grpc::ServerUnaryReactor* EstimatePoses(grpc::CallbackServerContext* context,
                                          const v1::EstimatePosesRequest* request,
                                          v1::EstimatePosesResponse* reply) override {
    return Answer(context, "EstimatePoses", [&](const Call& call) {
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
      return AnswerPoses(call, pose_.get(), *mask_pose_, queries, replies, "queries");
    });
  }

  grpc::ServerUnaryReactor* ListModels(grpc::CallbackServerContext* context,
                                       const v1::ListModelsRequest* request,
                                       v1::ListModelsResponse* reply) override {
    return Answer(context, "ListModels",
                  [&](const Call& call) { return AnswerListModels(call, *request, reply); });
  }

  grpc::ServerUnaryReactor* GetModel(grpc::CallbackServerContext* context,
                                     const v1::GetModelRequest* request,
                                     v1::Model* reply) override {
    return Answer(context, "GetModel",
                  [&](const Call& call) { return AnswerGetModel(call, *request, reply); });
  }

  grpc::ServerUnaryReactor* GetDMasks(grpc::CallbackServerContext* context,
                                      const v1::GetDMasksRequest* request,
                                      v1::GetDMasksResponse* reply) override {
    return Answer(context, "GetDMasks",
                  [&](const Call& call) { return AnswerGetDMasks(call, *request, reply); });
  }

  grpc::ServerUnaryReactor* Retrieve(grpc::CallbackServerContext* context,
                                     const v1::RetrieveRequest* request,
                                     v1::RetrieveResponse* reply) override {
    return Answer(context, "Retrieve",
                  [&](const Call& call) { return AnswerRetrieve(call, *request, reply); });
  }

  grpc::ServerUnaryReactor* RenderDMasks(grpc::CallbackServerContext* context,
                                         const v1::RenderDMasksRequest* request,
                                         v1::RenderDMasksResponse* reply) override {
    return Answer(context, "RenderDMasks",
                  [&](const Call& call) { return AnswerRenderDMasks(call, *request, reply); });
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
  template <typename Body>
  grpc::ServerUnaryReactor* Answer(grpc::CallbackServerContext* context, const char* method,
                                   const Body& body) {
    const auto start = std::chrono::steady_clock::now();
    grpc::ServerUnaryReactor* reactor = context->DefaultReactor();
    grpc::Status status = Authorize(*context);
    if (status.ok()) {
      const std::shared_ptr<const ServingState> serving = state();
      status = body(Call{*serving, options_, metrics_, *context});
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
