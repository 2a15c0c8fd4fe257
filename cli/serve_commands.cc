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
#include "util/flags.h"
#include "util/parallel.h"
#include "util/status.h"

namespace dmask {

namespace {

// What serve reads: the server's options, and what the command does itself.
struct ServeState {
  ServerOptions server = [] {
    ServerOptions options;
    options.worker_threads = HardwareThreads();
    return options;
  }();
  std::string model;       // the pose model folder; empty: none
  bool no_mirror = false;  // switches PoseModelOptions::mirror off
  bool no_render = false;
  std::string log_level = "info";
  int max_message_mib = ServerOptions().max_message_bytes >> 20;
  double grace_seconds = 10;
  bool json = false;
};

void BindServe(Flags* flags, ServeState* state) {
  ServerOptions& server = state->server;
  flags->String("cache", &server.cache_path, "FILE", "the cache to serve (required)")
      .String("index", &server.index_path, "FILE", "its retrieval index")
      .Default("FILE.index when it exists")
      .String("listen", &server.listen, "HOST:PORT", "port 0 picks a free one")
      .String("token-file", &server.token_file, "F",
              "require 'authorization: Bearer <token>' (the file's content)")
      .String("tls-cert", &server.tls_cert_file, "F",
              "serve TLS with this PEM certificate (and --tls-key)")
      .String("tls-key", &server.tls_key_file, "F", "the certificate's PEM key")
      .String("client-ca", &server.client_ca_file, "F",
              "require client certificates signed by this PEM CA (mTLS)")
      .Switch("insecure", &server.insecure, "allow a non-loopback address without TLS or a token")
      .Switch("no-render", &state->no_render, "switch RenderDMasks (mesh uploads) off")
      .List("library-root", &server.library_roots, "D,...",
            "Precompute may read libraries under these folders")
      .Default("none, Precompute switched off")
      .String("metrics-listen", &server.metrics_listen, "HOST:PORT",
              "Prometheus metrics over HTTP at /metrics")
      .Default("off")
      .String("model", &state->model, "DIR",
              "a pose model folder (stage 1 + stage 2 and their encoders): EstimatePose and "
              "EstimatePoses")
      .Default("off")
      .Switch("no-mirror", &state->no_mirror,
              "--model answers from each crop alone, not from the mean over the crop and its "
              "mirror (test-time mirroring; one pass of the networks instead of two)")
      .Int("max-pose-batch", &server.max_pose_batch, 1, 4096, "queries per EstimatePoses call")
      .String("view-prior", &server.view_prior_file, "TSV",
              "a camera table for EstimatePose from the mask alone and for Retrieve (see dmask "
              "pose and dmask retrieve --view-prior)")
      .Default("none")
      .List("fine-cache", &server.fine_cache_paths, "F[,F]",
            "Retrieve reranks its best models on these finer D-masks (see dmask retrieve "
            "--fine-cache)")
      .Default("none")
      .Custom("log-level", "L",
              "info (start, reloads, drain) or debug (also one JSON line per call on stderr: "
              "method, code, ms, peer, error)",
              [state](const std::string& text) {
                if (text != "info" && text != "debug") {
                  return UsageError(
                      absl::StrCat("--log-level must be info or debug, got '", text, "'"));
                }
                state->log_level = text;
                return absl::OkStatus();
              })
      .Default(state->log_level)
      .Int("max-message-mib", &state->max_message_mib, 1, 2047, "largest request or reply")
      .Double("grace", &state->grace_seconds, 0, 3600, "seconds to let calls finish on SIGTERM");
  BindJobs(flags, &server.worker_threads, "threads for exact retrieval");
  flags->Switch("json", &state->json, "print the address as JSON");
}

absl::Status Serve(ServeState& state, const PoseModelLoader& load) {
  ServerOptions& options = state.server;
  options.enable_render = !state.no_render;
  options.log_requests = state.log_level == "debug";
  options.max_message_bytes = state.max_message_mib << 20;
  if (absl::Status status = options.Check(); !status.ok()) return UsageError(status.message());
  std::unique_ptr<const PoseModel> pose;
  if (!state.model.empty()) {
    DMASK_CHECK(load != nullptr);  // dmask hands serve --model to dmask-net
    PoseModelOptions pose_options;
    pose_options.threads = options.worker_threads;
    if (state.no_mirror) pose_options.mirror = false;
    DMASK_ASSIGN_OR_RETURN(pose, load(state.model, pose_options));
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
  if (state.json) {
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
    std::cerr << "dmask serve: draining (up to " << state.grace_seconds << " s)" << std::endl;
    server->Shutdown(state.grace_seconds);
    server->Wait();
    return absl::OkStatus();
  }
}

}  // namespace

absl::Status RunServe(const Args& args, const PoseModelLoader& load) {
  return RunBound(args, BindServe,
                  [&load](const Args&, ServeState& state) { return Serve(state, load); });
}

std::vector<NamedCommand> ServeCommands() {
  Command serve = BoundCommand<ServeState>(
      "dmask serve --cache FILE [--index FILE] [--listen 127.0.0.1:50051] [--json]",
      "Serves dmask.v1.DMaskService over gRPC (plus grpc.health.v1 and reflection) from the\n"
      "cache and its index (without one, Retrieve needs exact). Prints the address it listens\n"
      "on. SIGHUP reloads the cache and index with no failed call; SIGTERM or SIGINT stops\n"
      "taking calls, lets those in flight finish, exits 0.\n",
      BindServe, [](const Args&, ServeState& state) { return Serve(state, nullptr); });
  serve.needs_network = [](const Args& args) { return args.Has("model"); };
  return {{"serve", std::move(serve)}};
}

}  // namespace dmask
