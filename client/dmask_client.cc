#include "client/dmask_client.h"

#include <grpcpp/grpcpp.h>

#include <chrono>
#include <thread>

#include "absl/strings/str_cat.h"
#include "util/file.h"

namespace dmask {

absl::Status ClientOptions::Check() const {
  if (server.empty()) return absl::InvalidArgumentError("no server address");
  if (!(deadline_seconds > 0)) return absl::InvalidArgumentError("the deadline must be positive");
  if (retries < 0) return absl::InvalidArgumentError("retries must not be negative");
  if (tls_cert_file.empty() != tls_key_file.empty()) {
    return absl::InvalidArgumentError(
        "a client certificate needs its key, and the other way round");
  }
  if (!tls_cert_file.empty() && tls_ca_file.empty()) {
    return absl::InvalidArgumentError("a client certificate needs TLS: give the server's CA too");
  }
  return absl::OkStatus();
}

DMaskClient::DMaskClient(const ClientOptions& options,
                         const std::shared_ptr<grpc::ChannelCredentials>& credentials)
    : options_(options) {
  grpc::ChannelArguments arguments;
  arguments.SetMaxReceiveMessageSize(options.max_message_bytes);
  arguments.SetMaxSendMessageSize(options.max_message_bytes);
  stub_ =
      v1::DMaskService::NewStub(grpc::CreateCustomChannel(options.server, credentials, arguments));
}

absl::StatusOr<std::unique_ptr<DMaskClient>> DMaskClient::Connect(const ClientOptions& options) {
  if (absl::Status status = options.Check(); !status.ok()) return status;
  std::shared_ptr<grpc::ChannelCredentials> credentials = grpc::InsecureChannelCredentials();
  if (!options.tls_ca_file.empty()) {
    grpc::SslCredentialsOptions tls;
    auto read = [](const std::string& path, std::string* out) {
      auto text = ReadFile(path, 1 << 20);
      if (!text.ok()) return text.status();
      *out = std::move(text).value();
      return absl::OkStatus();
    };
    if (absl::Status status = read(options.tls_ca_file, &tls.pem_root_certs); !status.ok()) {
      return status;
    }
    if (!options.tls_cert_file.empty()) {
      if (absl::Status status = read(options.tls_cert_file, &tls.pem_cert_chain); !status.ok()) {
        return status;
      }
      if (absl::Status status = read(options.tls_key_file, &tls.pem_private_key); !status.ok()) {
        return status;
      }
    }
    credentials = grpc::SslCredentials(tls);
  }
  return std::unique_ptr<DMaskClient>(new DMaskClient(options, credentials));
}

template <typename Request, typename Reply, typename Method>
absl::StatusOr<Reply> DMaskClient::Call(const Request& request, Method method) {
  const auto deadline =
      std::chrono::system_clock::now() +
      std::chrono::microseconds(static_cast<int64_t>(options_.deadline_seconds * 1e6));
  auto backoff = std::chrono::milliseconds(50);
  for (int attempt = 0;; ++attempt) {
    grpc::ClientContext context;
    context.set_deadline(deadline);
    if (!options_.token.empty()) {
      context.AddMetadata("authorization", absl::StrCat("Bearer ", options_.token));
    }
    Reply reply;
    const grpc::Status status = ((*stub_).*method)(&context, request, &reply);
    if (status.ok()) return reply;
    const bool retry = status.error_code() == grpc::StatusCode::UNAVAILABLE &&
                       attempt < options_.retries &&
                       std::chrono::system_clock::now() + backoff < deadline;
    if (!retry) {
      // gRPC's codes are absl's, number for number.
      return absl::Status(static_cast<absl::StatusCode>(status.error_code()),
                          status.error_message());
    }
    std::this_thread::sleep_for(backoff);
    backoff *= 2;
  }
}

absl::StatusOr<v1::ServerInfo> DMaskClient::GetServerInfo() {
  return Call<v1::GetServerInfoRequest, v1::ServerInfo>(v1::GetServerInfoRequest(),
                                                        &v1::DMaskService::Stub::GetServerInfo);
}

absl::StatusOr<v1::ListModelsResponse> DMaskClient::ListModels(
    const v1::ListModelsRequest& request) {
  return Call<v1::ListModelsRequest, v1::ListModelsResponse>(request,
                                                             &v1::DMaskService::Stub::ListModels);
}

absl::StatusOr<v1::Model> DMaskClient::GetModel(const std::string& id) {
  v1::GetModelRequest request;
  request.set_id(id);
  return Call<v1::GetModelRequest, v1::Model>(request, &v1::DMaskService::Stub::GetModel);
}

absl::StatusOr<v1::GetDMasksResponse> DMaskClient::GetDMasks(const v1::GetDMasksRequest& request) {
  return Call<v1::GetDMasksRequest, v1::GetDMasksResponse>(request,
                                                           &v1::DMaskService::Stub::GetDMasks);
}

absl::StatusOr<v1::PoseEstimate> DMaskClient::EstimatePose(const v1::EstimatePoseRequest& request) {
  return Call<v1::EstimatePoseRequest, v1::PoseEstimate>(request,
                                                         &v1::DMaskService::Stub::EstimatePose);
}

absl::StatusOr<v1::EstimatePosesResponse> DMaskClient::EstimatePoses(
    const v1::EstimatePosesRequest& request) {
  return Call<v1::EstimatePosesRequest, v1::EstimatePosesResponse>(
      request, &v1::DMaskService::Stub::EstimatePoses);
}

absl::StatusOr<v1::RetrieveResponse> DMaskClient::Retrieve(const v1::RetrieveRequest& request) {
  return Call<v1::RetrieveRequest, v1::RetrieveResponse>(request,
                                                         &v1::DMaskService::Stub::Retrieve);
}

absl::StatusOr<v1::RenderDMasksResponse> DMaskClient::RenderDMasks(
    const v1::RenderDMasksRequest& request) {
  return Call<v1::RenderDMasksRequest, v1::RenderDMasksResponse>(
      request, &v1::DMaskService::Stub::RenderDMasks);
}

absl::StatusOr<v1::PrecomputeProgress> DMaskClient::Precompute(
    const v1::PrecomputeRequest& request,
    const std::function<void(const v1::PrecomputeProgress&)>& on_progress) {
  grpc::ClientContext context;
  context.set_deadline(
      std::chrono::system_clock::now() +
      std::chrono::microseconds(static_cast<int64_t>(options_.deadline_seconds * 1e6)));
  if (!options_.token.empty()) {
    context.AddMetadata("authorization", absl::StrCat("Bearer ", options_.token));
  }
  std::unique_ptr<grpc::ClientReader<v1::PrecomputeProgress>> reader =
      stub_->Precompute(&context, request);
  v1::PrecomputeProgress message, last;
  while (reader->Read(&message)) {
    if (on_progress) on_progress(message);
    last = message;
  }
  const grpc::Status status = reader->Finish();
  if (!status.ok()) {
    return absl::Status(static_cast<absl::StatusCode>(status.error_code()), status.error_message());
  }
  return last;
}

}  // namespace dmask
