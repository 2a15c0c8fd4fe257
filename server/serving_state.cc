#include "server/serving_state.h"

#include <set>

#include "index/exact_retrieval.h"
#include "index/template_matcher.h"
#include "util/file.h"
#include "util/status.h"

namespace dmask {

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

}  // namespace dmask
