#include "cli/retriever.h"

#include "absl/strings/str_cat.h"
#include "cli/commands.h"
#include "index/exact_retrieval.h"
#include "util/file.h"
#include "util/parallel.h"
#include "util/status.h"

namespace dmask {

absl::StatusOr<MaskIndexOptions> IndexOptionsFromArgs(const Args& args) {
  MaskIndexOptions options;
  if (args.Has("descriptor")) {
    DMASK_ASSIGN_OR_RETURN(options.descriptor.kind, ParseDescriptorKind(args.Get("descriptor")));
  }
  DMASK_ASSIGN_OR_RETURN(options.descriptor.side,
                         args.GetInt("descriptor-side", options.descriptor.side, 2, 64));
  DMASK_ASSIGN_OR_RETURN(options.descriptor.pca_dims,
                         args.GetInt("pca", options.descriptor.pca_dims, 0, 4096));
  DMASK_ASSIGN_OR_RETURN(options.matching.match_size,
                         args.GetInt("match-size", options.matching.match_size, 8, 64));
  DMASK_ASSIGN_OR_RETURN(options.shortlist, args.GetInt("shortlist", options.shortlist, 1, 100000));
  options.search.backend = args.Get("backend", options.search.backend);
  if (absl::Status status = options.Check(); !status.ok()) return UsageError(status.message());
  return options;
}

absl::StatusOr<std::unique_ptr<Retriever>> OpenRetriever(const Args& args) {
  if (!args.Has("cache") && !args.Has("index")) {
    return UsageError("give --cache FILE (its index, or --exact) or --index FILE");
  }
  DMASK_ASSIGN_OR_RETURN(const MaskIndexOptions options, IndexOptionsFromArgs(args));
  DMASK_ASSIGN_OR_RETURN(const int jobs, args.GetInt("jobs", HardwareThreads(), 1, 1024));
  auto retriever = std::make_unique<Retriever>();
  CacheReader* cache = nullptr;
  if (args.Has("cache")) {
    DMASK_ASSIGN_OR_RETURN(retriever->cache, OpenCache(args));
    cache = retriever->cache.get();
  }
  if (args.Has("index") || !args.Has("exact")) {
    const std::string path = args.Get("index", cache ? DefaultIndexPath(cache->path()) : "");
    if (!FileExists(path)) {
      return absl::NotFoundError(absl::StrCat("no index at '", path,
                                              "': build it with dmask index build --cache ",
                                              cache ? cache->path() : "FILE", ", or use --exact"));
    }
    if (cache) {
      DMASK_ASSIGN_OR_RETURN(retriever->index, MaskIndex::LoadForCache(path, *cache, options));
    } else {
      DMASK_ASSIGN_OR_RETURN(retriever->index, MaskIndex::Load(path, options));
    }
  } else {
    DMASK_ASSIGN_OR_RETURN(retriever->cache_gallery,
                           GalleryFromCache(*cache, options.matching.match_size, jobs));
  }
  retriever->gallery = retriever->index ? &retriever->index->gallery() : &retriever->cache_gallery;
  const Retriever* self = retriever.get();
  const bool exact = args.Has("exact");
  const TemplateMatchOptions matching = options.matching;
  retriever->retrieve = [self, exact, matching,
                         jobs](const RetrievalRequest& request) -> absl::StatusOr<RetrievalResult> {
    if (exact) return RetrieveExact(*self->gallery, request, matching, jobs);
    return self->index->Retrieve(request);
  };
  return retriever;
}

}  // namespace dmask
