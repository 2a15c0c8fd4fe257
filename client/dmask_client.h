#pragma once

// A C++ client of dmask.v1.DMaskService: one channel, a deadline per call, bearer
// token metadata, and retries with backoff for the calls that are safe to
// repeat (all of these are idempotent) when the server is unavailable.
// Errors come back as absl::Status with the server's code and message.
// Thread safe: calls may run concurrently.

#include <grpcpp/security/credentials.h>

#include <functional>
#include <memory>
#include <string>

#include "absl/status/statusor.h"
#include "dmask/v1/dmask.grpc.pb.h"

namespace dmask {

struct ClientOptions {
  std::string server = "127.0.0.1:50051";
  std::string token;          // sent as "authorization: Bearer <token>"; empty: none
  std::string tls_ca_file;    // PEM roots to verify the server by; empty: no TLS
  std::string tls_cert_file;  // PEM client certificate and key, for mTLS
  std::string tls_key_file;
  double deadline_seconds = 10.0;  // per call, retries included
  int retries = 3;                 // extra attempts on UNAVAILABLE
  int max_message_bytes = 64 << 20;

  absl::Status Check() const;
};

class DMaskClient {
 public:
  static absl::StatusOr<std::unique_ptr<DMaskClient>> Connect(const ClientOptions& options);

  absl::StatusOr<v1::ServerInfo> GetServerInfo();
  absl::StatusOr<v1::ListModelsResponse> ListModels(const v1::ListModelsRequest& request);
  absl::StatusOr<v1::Model> GetModel(const std::string& id);
  absl::StatusOr<v1::GetDMasksResponse> GetDMasks(const v1::GetDMasksRequest& request);
  absl::StatusOr<v1::RetrieveResponse> Retrieve(const v1::RetrieveRequest& request);
  absl::StatusOr<v1::PoseEstimate> EstimatePose(const v1::EstimatePoseRequest& request);
  absl::StatusOr<v1::EstimatePosesResponse> EstimatePoses(const v1::EstimatePosesRequest& request);
  absl::StatusOr<v1::RenderDMasksResponse> RenderDMasks(const v1::RenderDMasksRequest& request);
  // Streams the job's progress to `on_progress`; returns the last message.
  // Not retried: a job is long and the server finishes it even if the call
  // breaks.
  absl::StatusOr<v1::PrecomputeProgress> Precompute(
      const v1::PrecomputeRequest& request,
      const std::function<void(const v1::PrecomputeProgress&)>& on_progress);

 private:
  DMaskClient(const ClientOptions& options,
              const std::shared_ptr<grpc::ChannelCredentials>& credentials);
  template <typename Request, typename Reply, typename Method>
  absl::StatusOr<Reply> Call(const Request& request, Method method);

  ClientOptions options_;
  std::unique_ptr<v1::DMaskService::Stub> stub_;
};

}  // namespace dmask
