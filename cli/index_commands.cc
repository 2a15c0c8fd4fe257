// dmask index build and retrieve: the retrieval index and queries against it.

#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "cli/commands.h"
#include "cli/retriever.h"
#include "codec/image_io.h"
#include "dataset/view_prior.h"
#include "index/fine_rerank.h"
#include "index/mask_index.h"
#include "index/neighbour_search.h"
#include "index/query_mask.h"
#include "index/retrieval_sheet.h"
#include "util/args.h"
#include "util/file.h"
#include "util/parallel.h"
#include "util/status.h"

namespace dmask {
namespace {

constexpr char kIndexHelp[] =
    "  --descriptor D       distance (default) or area, on D x D cells (--descriptor-side 16)\n"
    "  --pca N              keep N principal components (default 32; 0 keeps all)\n"
    "  --match-size R       masks are matched at R x R (default 64, at most 64)\n"
    "  --jobs N             threads (default: all cores)\n";

nlohmann::json HitsJson(const std::vector<RetrievalHit>& hits) {
  nlohmann::json json = nlohmann::json::array();
  for (const RetrievalHit& hit : hits) {
    json.push_back({{"model_id", hit.model_id},
                    {"instance", hit.instance},
                    {"category", hit.category},
                    {"azimuth_bin", hit.azimuth_bin},
                    {"elevation_bin", hit.elevation_bin},
                    {"score", hit.score}});
  }
  return json;
}

absl::Status RunIndex(const Args& args) {
  if (args.positionals().size() != 1 || args.positionals()[0] != "build") {
    return UsageError(
        "usage: dmask index build (--cache FILE | --annotations JSON --root DIR --out FILE)");
  }
  if (args.Has("cache") == args.Has("annotations")) {
    return UsageError("give either --cache FILE or --annotations JSON");
  }
  DMASK_ASSIGN_OR_RETURN(int jobs, args.GetInt("jobs", HardwareThreads(), 1, 1024));
  DMASK_ASSIGN_OR_RETURN(const MaskIndexOptions options, IndexOptionsFromArgs(args));
  const auto start = std::chrono::steady_clock::now();
  std::string out;
  absl::StatusOr<Gallery> gallery;
  if (args.Has("cache")) {
    DMASK_ASSIGN_OR_RETURN(auto cache, OpenCache(args));
    out = args.Get("out", DefaultIndexPath(cache->path()));
    gallery = GalleryFromCache(*cache, options.matching.match_size, jobs);
  } else {
    if (!args.Has("out") || !args.Has("root")) {
      return UsageError("an index of --annotations needs --root DIR and --out FILE");
    }
    out = args.Get("out");
    GridSpec grid;
    DMASK_RETURN_IF_ERROR(ReadGridBins(args, &grid));
    gallery = GalleryFromAnnotations(args.Get("annotations"), args.Get("root"), grid,
                                     QueryMaskOptions(), options.matching.match_size, jobs);
  }
  DMASK_RETURN_IF_ERROR(gallery.status());
  const int64_t masks = gallery->size();
  const std::string source = gallery->source_path, source_hash = gallery->source.ToHex();
  DMASK_ASSIGN_OR_RETURN(auto index, MaskIndex::Create(std::move(gallery).value(), options, jobs));
  DMASK_RETURN_IF_ERROR(index->Save(out));
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (args.Has("json")) {
    PrintJson({{"source", source},
               {"index", out},
               {"masks", masks},
               {"descriptor", DescriptorKindName(options.descriptor.kind)},
               {"dims", options.descriptor.dims()},
               {"seconds", seconds},
               {"source_hash", source_hash}});
  } else {
    std::cout << "indexed " << masks << " masks of " << source << " into " << out << " in "
              << seconds << " s\n";
  }
  return absl::OkStatus();
}

// The fine rerank's views as JSON, beside the models they rank.
nlohmann::json FineViewsJson(const FineRerankResult& fine) {
  nlohmann::json json = nlohmann::json::array();
  for (size_t i = 0; i < fine.views.size(); ++i) {
    const FineView& view = fine.views[i];
    json.push_back({{"model_id", fine.models[i].model_id},
                    {"instance", fine.models[i].instance},
                    {"azimuth_deg", view.azimuth_deg},
                    {"elevation_deg", view.elevation_deg},
                    {"distance", view.distance},
                    {"iou", view.iou},
                    {"fit", view.fit}});
  }
  return json;
}

absl::Status RunRetrieve(const Args& args) {
  DMASK_ASSIGN_OR_RETURN(const std::unique_ptr<Retriever> retriever, OpenRetriever(args));
  const CacheReader* cache = retriever->cache.get();
  const Gallery& gallery = *retriever->gallery;
  const RetrieveFunction& retrieve = retriever->retrieve;
  if (args.Has("mask") == args.Has("queries")) {
    return UsageError("give either --mask PNG or --queries LIST");
  }
  RetrievalRequest request;
  DMASK_ASSIGN_OR_RETURN(request.top_k, args.GetInt("top", request.top_k, 1, 1000));
  ViewPrior prior;
  if (args.Has("view-prior")) {
    DMASK_ASSIGN_OR_RETURN(prior, ViewPrior::Read(args.Get("view-prior")));
    request.view_prior = &prior;
  }
  DMASK_ASSIGN_OR_RETURN(request.prior_weight,
                         args.GetDouble("prior-weight", request.prior_weight, 0, 100));
  QueryMaskOptions query_options;
  query_options.mask_size = cache ? cache->options().mask_size : query_options.mask_size;
  request.mask_size = query_options.mask_size;
  // --fine-cache F[,F...]: the best models reranked on finer D-masks.
  std::unique_ptr<FineReranker> fine;
  if (args.Has("fine-cache")) {
    FineRerankOptions fine_options;
    DMASK_ASSIGN_OR_RETURN(fine_options.candidates,
                           args.GetInt("fine-candidates", fine_options.candidates, 1, 100));
    DMASK_ASSIGN_OR_RETURN(
        fine,
        FineReranker::Create(
            gallery, absl::StrSplit(args.Get("fine-cache"), ',', absl::SkipEmpty()), fine_options));
  }

  // One query: its normalized mask, the retrieval, and the fine rerank.
  struct Answer {
    std::vector<uint8_t> query;
    RetrievalResult result;
    std::optional<FineRerankResult> fine;
  };
  auto answer = [&](const std::string& path,
                    const std::string& category) -> absl::StatusOr<Answer> {
    Answer out;
    DMASK_ASSIGN_OR_RETURN(const cv::Mat image, ReadMaskImage(path, query_options));
    absl::StatusOr<std::vector<uint8_t>> query = NormalizeMask(image, query_options);
    if (!query.ok()) {
      return absl::Status(query.status().code(),
                          absl::StrCat("'", path, "': ", query.status().message()));
    }
    out.query = std::move(query).value();
    RetrievalRequest asked = request;
    asked.packed_query = out.query.data();
    asked.category = category;
    if (!fine) {
      DMASK_ASSIGN_OR_RETURN(out.result, retrieve(asked));
      return out;
    }
    DMASK_ASSIGN_OR_RETURN(const MaskCut cut, CutByBorder(image, query_options));
    DMASK_ASSIGN_OR_RETURN(out.fine, fine->Retrieve(asked, cut, retrieve));
    out.result = out.fine->indexed;
    return out;
  };
  auto answer_json = [](const Answer& found) {
    nlohmann::json json = {
        {"hits", HitsJson(found.result.hits)},
        {"models", HitsJson(found.fine ? found.fine->models : found.result.per_model)}};
    if (found.fine) json["fine"] = FineViewsJson(*found.fine);
    return json;
  };

  if (args.Has("mask")) {
    const std::string category = args.Get("category");
    DMASK_ASSIGN_OR_RETURN(const Answer found, answer(args.Get("mask"), category));
    if (args.Has("sheet")) {
      DMASK_RETURN_IF_ERROR(
          WriteImage(args.Get("sheet"),
                     RetrievalSheet(found.query, request.mask_size, found.result, gallery)));
    }
    if (args.Has("json")) {
      nlohmann::json json = {{"query", args.Get("mask")}, {"category", category}};
      json.update(answer_json(found));
      PrintJson(json);
      return absl::OkStatus();
    }
    for (const RetrievalHit& hit : found.result.hits) {
      std::printf("%.4f  %s  (%s)  azimuth bin %d, elevation bin %d\n", hit.score,
                  hit.model_id.c_str(), hit.category.c_str(), hit.azimuth_bin, hit.elevation_bin);
    }
    if (found.fine) {
      std::printf("reranked on finer views (IoU + prior):\n");
      for (size_t i = 0; i < found.fine->views.size(); ++i) {
        const FineView& view = found.fine->views[i];
        std::printf("%.4f  %s  azimuth %.1f, elevation %.1f, distance %.1f (IoU %.4f)\n", view.fit,
                    found.fine->models[i].model_id.c_str(), view.azimuth_deg, view.elevation_deg,
                    view.distance, view.iou);
      }
    }
    return absl::OkStatus();
  }

  // Batch: one JSON object per line, in input order; a bad line gets an error
  // object and the rest go on.
  std::ifstream list(args.Get("queries"));
  if (!list) {
    return absl::NotFoundError(absl::StrCat("cannot read query list '", args.Get("queries"), "'"));
  }
  std::string line;
  int failed = 0;
  while (std::getline(list, line)) {
    const absl::string_view trimmed = absl::StripAsciiWhitespace(line);
    if (trimmed.empty() || trimmed[0] == '#') continue;
    // "PNG [CATEGORY]"; the path may hold spaces: the category is the last
    // word unless the whole line names a file.
    std::string path(trimmed), category;
    const size_t last_space = trimmed.find_last_of(" \t");
    if (last_space != absl::string_view::npos && !FileExists(path)) {
      path = std::string(absl::StripTrailingAsciiWhitespace(trimmed.substr(0, last_space)));
      category = std::string(trimmed.substr(last_space + 1));
    }
    nlohmann::json json = {{"query", path}, {"category", category}};
    const absl::StatusOr<Answer> found = answer(path, category);
    if (found.ok()) {
      json.update(answer_json(*found));
    } else {
      json["error"] = std::string(found.status().message());
      ++failed;
    }
    std::cout << json.dump() << "\n" << std::flush;
  }
  if (failed > 0) {
    return absl::UnknownError(absl::StrCat(failed, " queries failed (see their \"error\")"));
  }
  return absl::OkStatus();
}

}  // namespace

std::vector<NamedCommand> IndexCommands() {
  return {
      {"index",
       {"dmask index build (--cache FILE | --annotations JSON --root DIR --out FILE) [--json]",
        "Builds a retrieval index (default FILE.index for a cache): the gallery's masks at\n"
        "R x R, a descriptor of each for the shortlist, and the identity of the source.\n"
        "  --cache FILE         gallery: every view of every model of the cache\n"
        "  --annotations JSON   gallery: the object masks of a pix3d.json or Mesh R-CNN split,\n"
        "                       read under --root DIR, binned by their annotated poses\n"
        "                       (--azimuth-bins 9, --elevation-bins 5)\n" +
            std::string(kIndexHelp),
        {"cache", "annotations", "root", "out", "jobs", "azimuth-bins", "elevation-bins",
         "descriptor", "descriptor-side", "pca", "match-size", "shortlist", "backend"},
        {"json"},
        RunIndex}},
      {"retrieve",
       {"dmask retrieve (--cache FILE | --index FILE) (--mask PNG | --queries LIST) [--exact] "
        "[--category C] [--top 5] [--json]",
        "Finds the CAD models (and views) whose masks best explain an object mask: the mask\n"
        "is normalized like a D-mask (tight crop, centred square, area resampling; grey >= 128\n"
        "is the object), then scored against gallery masks of the category by multi-scale\n"
        "template matching (normalized cross-correlation at the best scale and shift, in\n"
        "[0, 1], 1 = identical masks; comparable across queries).\n"
        "  --exact              brute-force template matching over every gallery mask, the\n"
        "                       paper's method; without it, the index gives a shortlist that\n"
        "                       template matching reranks\n"
        "  --index FILE         the index to use (default: FILE.index of --cache)\n"
        "  --mask PNG           one query\n"
        "  --queries LIST       lines 'PNG [CATEGORY]' (the path may hold spaces); one JSON\n"
        "                       object per line out, in order\n"
        "  --category C         only models of this category\n"
        "  --top K              hits to return (default 5); 'models' holds each model's best view\n"
        "  --shortlist N        candidates reranked (default 16)\n"
        "  --backend B          shortlist search: auto (default: exact up to " +
            std::to_string(NeighbourSearchOptions().auto_exact_limit) +
            " masks per\n"
            "                       category, flann-kdtree above), flann-linear, flann-kdtree,\n"
            "                       faiss-hnsw, faiss-flat\n"
            "  --view-prior TSV     order views that match alike by how often the category is\n"
            "                       photographed from them (a camera table: dmask dataset stats\n"
            "                       --cameras-out; see dmask pose --view-prior)\n"
            "  --prior-weight W     the prior's weight against the matching score (default " +
            absl::StrCat(RetrievalRequest().prior_weight) +
            ")\n"
            "  --fine-cache F[,F]   rerank the best models on finer D-masks of the same models\n"
            "                       (e.g. dmask precompute --azimuth-bins 72 --elevation-bins 20\n"
            "                       --size 64, one cache per camera distance, the usual one\n"
            "                       first; see docs/retrieval.md); 'models' then comes in that\n"
            "                       order\n"
            "  --fine-candidates N  the index's best models reranked (default " +
            std::to_string(FineRerankOptions().candidates) +
            "; as many are\n"
            "                       retrieved when --top is smaller, and --top returned)\n"
            "  --sheet PNG          a picture of the query beside its top hits (with --mask)\n"
            "  --jobs N             threads (default: all cores)\n",
        {"cache", "mask", "queries", "category", "top", "sheet", "jobs", "index", "shortlist",
         "backend", "view-prior", "prior-weight", "fine-cache", "fine-candidates"},
        {"exact", "json"},
        RunRetrieve}},
  };
}

}  // namespace dmask
