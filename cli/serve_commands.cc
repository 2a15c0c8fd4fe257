// dmask serve: the gRPC server.

#include <pthread.h>
#include <signal.h>

#include <iostream>
#include <nlohmann/json.hpp>
#include <string>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "cli/commands.h"
#include "cli/network.h"
#include "server/dmask_server.h"
#include "util/args.h"
#include "util/check.h"
#include "util/parallel.h"
#include "util/status.h"

namespace dmask {

absl::Status RunServe(const Args& args, const PoseModelLoader& load) {
  ServerOptions options;
  options.cache_path = args.Get("cache");
  options.index_path = args.Get("index");
  options.listen = args.Get("listen", options.listen);
  options.token_file = args.Get("token-file");
  options.tls_cert_file = args.Get("tls-cert");
  options.tls_key_file = args.Get("tls-key");
  options.client_ca_file = args.Get("client-ca");
  options.insecure = args.Has("insecure");
  options.enable_render = !args.Has("no-render");
  options.metrics_listen = args.Get("metrics-listen");
  options.view_prior_file = args.Get("view-prior", "");
  options.fine_cache_paths = absl::StrSplit(args.Get("fine-cache"), ',', absl::SkipEmpty());
  DMASK_ASSIGN_OR_RETURN(options.max_pose_batch,
                         args.GetInt("max-pose-batch", options.max_pose_batch, 1, 4096));
  if (args.Has("library-root")) {
    options.library_roots = absl::StrSplit(args.Get("library-root"), ',', absl::SkipEmpty());
  }
  const std::string log_level = args.Get("log-level", "info");
  if (log_level != "info" && log_level != "debug") {
    return UsageError(absl::StrCat("--log-level must be info or debug, got '", log_level, "'"));
  }
  options.log_requests = log_level == "debug";
  DMASK_ASSIGN_OR_RETURN(options.worker_threads, args.GetInt("jobs", HardwareThreads(), 1, 1024));
  DMASK_ASSIGN_OR_RETURN(const int max_message_mib, args.GetInt("max-message-mib", 64, 1, 2047));
  options.max_message_bytes = max_message_mib << 20;
  DMASK_ASSIGN_OR_RETURN(const double grace, args.GetDouble("grace", 10, 0, 3600));
  if (absl::Status status = options.Check(); !status.ok()) return UsageError(status.message());
  std::unique_ptr<const PoseModel> pose;
  if (args.Has("model")) {
    DMASK_CHECK(load != nullptr);  // dmask hands serve --model to dmask-net
    DMASK_ASSIGN_OR_RETURN(pose, load(args.Get("model"), options.worker_threads));
  }
  // Signals go to the loop below, not to whichever thread gRPC runs.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGHUP);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  DMASK_ASSIGN_OR_RETURN(auto server, DMaskServer::Start(options, std::move(pose)));
  const std::string host = options.listen.substr(0, options.listen.rfind(':'));
  if (args.Has("json")) {
    std::cout << nlohmann::json({{"listening", absl::StrCat(host, ":", server->port())},
                                 {"port", server->port()},
                                 {"metrics_port", server->metrics_port()}})
                     .dump()
              << std::endl;
  } else {
    std::cout << "listening on " << host << ":" << server->port() << std::endl;
  }
  for (;;) {
    int signal = 0;
    sigwait(&signals, &signal);
    if (signal == SIGHUP) {
      const absl::Status reloaded = server->Reload();
      std::cerr << "dmask serve: "
                << (reloaded.ok() ? std::string("reloaded the cache and index")
                                  : absl::StrCat("reload failed, still serving the old cache: ",
                                                 reloaded.message()))
                << std::endl;
      continue;
    }
    std::cerr << "dmask serve: draining (up to " << grace << " s)" << std::endl;
    server->Shutdown(grace);
    server->Wait();
    return absl::OkStatus();
  }
}

std::vector<NamedCommand> ServeCommands() {
  return {
      {"serve",
       {"dmask serve --cache FILE [--index FILE] [--listen 127.0.0.1:50051] [--json]",
        "Serves dmask.v1.DMaskService over gRPC (plus grpc.health.v1 and reflection) from the\n"
        "cache and its index (default FILE.index when it exists; without one, Retrieve needs\n"
        "exact). Prints the address it listens on. SIGHUP reloads the cache and index with no\n"
        "failed call; SIGTERM or SIGINT stops taking calls, lets those in flight finish, exits 0.\n"
        "  --listen HOST:PORT   default 127.0.0.1:50051; port 0 picks a free one\n"
        "  --token-file F       require 'authorization: Bearer <token>' (the file's content)\n"
        "  --tls-cert F --tls-key F   serve TLS with this PEM certificate and key\n"
        "  --client-ca F        require client certificates signed by this PEM CA (mTLS)\n"
        "  --insecure           allow a non-loopback address without TLS or a token\n"
        "  --no-render          switch RenderDMasks (mesh uploads) off\n"
        "  --library-root D,... Precompute may read libraries under these folders (default: none,\n"
        "                       Precompute switched off)\n"
        "  --metrics-listen HOST:PORT  Prometheus metrics over HTTP at /metrics (default off)\n"
        "  --model DIR          a pose model folder (stage 1 + stage 2 and their encoders):\n"
        "                       EstimatePose and EstimatePoses (default: off)\n"
        "  --max-pose-batch N   queries per EstimatePoses call (default 64)\n"
        "  --view-prior TSV     a camera table for EstimatePose from the mask alone and for\n"
        "                       Retrieve (see dmask pose and dmask retrieve --view-prior;\n"
        "                       default: none)\n"
        "  --fine-cache F[,F]   Retrieve reranks its best models on these finer D-masks (see\n"
        "                       dmask retrieve --fine-cache; default: none)\n"
        "  --log-level L        info (default: start, reloads, drain) or debug (also one JSON\n"
        "                       line per call on stderr: method, code, ms, peer, error)\n"
        "  --max-message-mib N  largest request or reply (default 64)\n"
        "  --grace S            seconds to let calls finish on SIGTERM (default 10)\n"
        "  --jobs N             threads for exact retrieval (default: all cores)\n",
        {"cache", "index", "listen", "token-file", "tls-cert", "tls-key", "client-ca",
         "metrics-listen", "max-message-mib", "grace", "jobs", "model", "max-pose-batch",
         "view-prior", "fine-cache"},
        {"insecure", "no-render", "json"},
        [](const Args& args) { return RunServe(args, nullptr); },
        [](const Args& args) { return args.Has("model"); }}},
  };
}

}  // namespace dmask
