#include "cli/retriever.h"

#include "absl/strings/str_cat.h"
#include "cli/commands.h"
#include "index/exact_retrieval.h"
#include "index/neighbour_search.h"
#include "util/file.h"
#include "util/parallel.h"
#include "util/status.h"

namespace dmask {

namespace {

void BindSearch(Flags* flags, MaskIndexOptions* options) {
  flags->Int("shortlist", &options->shortlist, 1, 100000, "candidates reranked")
      .String("backend", &options->search.backend, "B",
              absl::StrCat("shortlist search: auto (exact up to ",
                           NeighbourSearchOptions().auto_exact_limit,
                           " masks per category, flann-kdtree above), flann-linear, "
                           "flann-kdtree, faiss-hnsw, faiss-flat"));
}

}  // namespace

void BindIndexOptions(Flags* flags, MaskIndexOptions* options) {
  flags
      ->Custom("descriptor", "D", "distance or area, on D x D cells (--descriptor-side)",
               [options](const std::string& text) {
                 DMASK_ASSIGN_OR_RETURN(options->descriptor.kind, ParseDescriptorKind(text));
                 return absl::OkStatus();
               })
      .Default(DescriptorKindName(options->descriptor.kind))
      .Int("descriptor-side", &options->descriptor.side, 2, 64, "the descriptor's cells a side")
      .Int("pca", &options->descriptor.pca_dims, 0, 4096,
           "keep N principal components (0 keeps all)")
      .Int("match-size", &options->matching.match_size, 8, 64,
           "masks are matched at R x R (at most 64)")
      .Metavar("R");
  BindSearch(flags, options);
}

void BindRetriever(Flags* flags, RetrieverOptions* options) {
  flags->String("cache", &options->cache, "FILE", "the cache to retrieve from")
      .String("index", &options->index, "FILE", "the index to use")
      .Default("FILE.index of --cache")
      .Switch("exact", &options->exact,
              "brute-force template matching over every gallery mask, the paper's method; "
              "without it, the index gives a shortlist that template matching reranks");
  BindSearch(flags, &options->index_options);
  BindJobs(flags, &options->jobs, "threads");
}

absl::StatusOr<std::unique_ptr<Retriever>> OpenRetriever(const RetrieverOptions& given) {
  if (given.cache.empty() && given.index.empty()) {
    return UsageError("give --cache FILE (its index, or --exact) or --index FILE");
  }
  const MaskIndexOptions& options = given.index_options;
  if (absl::Status status = options.Check(); !status.ok()) return UsageError(status.message());
  const int jobs = given.jobs;
  auto retriever = std::make_unique<Retriever>();
  CacheReader* cache = nullptr;
  if (!given.cache.empty()) {
    DMASK_ASSIGN_OR_RETURN(retriever->cache, CacheReader::Open(given.cache));
    cache = retriever->cache.get();
  }
  if (!given.index.empty() || !given.exact) {
    const std::string path =
        !given.index.empty() ? given.index : (cache ? DefaultIndexPath(cache->path()) : "");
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
  const bool exact = given.exact;
  const TemplateMatchOptions matching = options.matching;
  retriever->retrieve = [self, exact, matching,
                         jobs](const RetrievalRequest& request) -> absl::StatusOr<RetrievalResult> {
    if (exact) return RetrieveExact(*self->gallery, request, matching, jobs);
    return self->index->Retrieve(request);
  };
  return retriever;
}

}  // namespace dmask
