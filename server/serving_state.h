#pragma once

// Internal to server/: what the server answers from, and what one call
// sees of the server (server/handlers.h).

#include <grpcpp/grpcpp.h>

#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "cache/cache.h"
#include "dataset/view_prior.h"
#include "index/fine_rerank.h"
#include "index/mask_index.h"
#include "server/dmask_server.h"
#include "server/metrics.h"

namespace dmask {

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

// The state `options` name, loaded from disk.
absl::StatusOr<std::shared_ptr<const ServingState>> LoadState(const ServerOptions& options);

// What a handler answers one call with. Thread safe as its parts are: the
// state is read-only, the metrics lock.
struct Call {
  const ServingState& state;  // the state the call started on
  const ServerOptions& options;
  Metrics& metrics;
  const grpc::CallbackServerContext& context;  // cancellation, deadline
};

}  // namespace dmask
