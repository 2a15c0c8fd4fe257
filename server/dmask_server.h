#pragma once

// The gRPC server of dmask.v1.DMaskService (proto/dmask/v1/dmask.proto): D-masks
// and shape retrieval from one cache and its index, shared read-only (the
// cache is mmapped). Reload() swaps in the cache and index as they are on
// disk now; calls in flight finish on the state they started with, so a
// swap fails no call. Shutdown() stops accepting calls and lets those in
// flight finish. Thread safe.
//
// Security: TLS with a certificate and key, optionally requiring client
// certificates signed by `client_ca_file` (mTLS); with a token file, every
// call must carry "authorization: Bearer <token>" (compared in constant
// time), else UNAUTHENTICATED. Without TLS or a token the server refuses to
// listen beyond loopback unless `insecure` is set.

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "pose/pose_model.h"

namespace grpc {
class Server;
}

namespace dmask {

class MetricsHttpServer;

struct ServerOptions {
  std::string listen = "127.0.0.1:50051";  // host:port; port 0 picks a free one
  std::string cache_path;
  std::string index_path;     // empty: CACHE.index when it exists, else exact retrieval only
  std::string token_file;     // empty: no token required
  std::string tls_cert_file;  // PEM; with tls_key_file, serve TLS
  std::string tls_key_file;
  std::string client_ca_file;  // PEM; require client certificates it signed
  bool insecure = false;       // allow a non-loopback address without TLS or token
  int max_message_bytes = 64 << 20;
  int worker_threads = 2;               // for exact retrieval and rendering
  bool enable_render = true;            // RenderDMasks
  int64_t max_upload_bytes = 32 << 20;  // RenderDMasks meshes
  double import_timeout_seconds = 30;
  // Precompute reads libraries only under these folders; none: switched off.
  std::vector<std::string> library_roots;
  // A camera table for the view prior (dataset/view_prior.h) of the mask-alone
  // pose and of Retrieve (as `dmask retrieve --view-prior`); empty: none.
  std::string view_prior_file;
  // Fine caches of the same libraries: Retrieve reranks its best models on
  // them (index/fine_rerank.h, as `dmask retrieve --fine-cache`); none: off.
  std::vector<std::string> fine_cache_paths;
  int max_pose_batch = 64;     // queries per EstimatePoses call
  std::string metrics_listen;  // host:port for Prometheus metrics over HTTP; empty: off
  bool log_requests = false;   // one JSON line per call on stderr (log level "debug")

  absl::Status Check() const;
};

class DMaskServer {
 public:
  ~DMaskServer();

  // `pose` answers EstimatePose and EstimatePoses with a photograph; null:
  // they fail with FAILED_PRECONDITION. It is loaded by the caller, so that
  // this library links no network (pose/pose_model.h).
  static absl::StatusOr<std::unique_ptr<DMaskServer>> Start(
      const ServerOptions& options, std::unique_ptr<const PoseModel> pose = nullptr);

  int port() const { return port_; }
  int metrics_port() const;  // 0 without metrics
  // Reloads the cache and its index from their paths.
  absl::Status Reload();
  // Stops accepting calls; waits up to `grace_seconds` for those in flight.
  void Shutdown(double grace_seconds);
  // Blocks until Shutdown() has finished.
  void Wait();

  // The service implementation; defined in the .cc only.
  class Service;

 private:
  DMaskServer() = default;

  std::unique_ptr<Service> service_;
  std::unique_ptr<grpc::Server> server_;
  std::unique_ptr<MetricsHttpServer> metrics_server_;
  int port_ = 0;
};

// Whether a "host:port" names a loopback host (localhost, 127.x, [::1]).
bool IsLoopbackAddress(const std::string& address);

}  // namespace dmask
