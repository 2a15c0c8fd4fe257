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
#include "util/flags.h"
#include "util/parallel.h"
#include "util/status.h"

namespace dmask {
namespace {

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

struct IndexState {
  std::string cache, annotations, root, out;
  GridSpec grid;  // of annotations
  int jobs = HardwareThreads();
  MaskIndexOptions options;
  bool json = false;
};

void BindIndex(Flags* flags, IndexState* state) {
  flags->String("cache", &state->cache, "FILE", "gallery: every view of every model of the cache")
      .String("annotations", &state->annotations, "JSON",
              "gallery: the object masks of a pix3d.json or Mesh R-CNN split, read under --root "
              "DIR, binned by their annotated poses (--azimuth-bins, --elevation-bins)")
      .String("root", &state->root, "DIR", "the dataset root of --annotations")
      .String("out", &state->out, "FILE", "the index")
      .Default("FILE.index of --cache");
  BindGridBins(flags, &state->grid);
  BindIndexOptions(flags, &state->options);
  BindJobs(flags, &state->jobs, "threads");
  flags->Switch("json", &state->json, "print the summary as JSON");
}

absl::Status RunIndex(const Args& args, IndexState& state) {
  if (args.positionals().size() != 1 || args.positionals()[0] != "build") {
    return UsageError(
        "usage: dmask index build (--cache FILE | --annotations JSON --root DIR --out FILE)");
  }
  if (state.cache.empty() == state.annotations.empty()) {
    return UsageError("give either --cache FILE or --annotations JSON");
  }
  const int jobs = state.jobs;
  const MaskIndexOptions& options = state.options;
  DMASK_RETURN_IF_ERROR(CheckedOptions(options));
  const auto start = std::chrono::steady_clock::now();
  std::string out;
  absl::StatusOr<Gallery> gallery;
  if (!state.cache.empty()) {
    DMASK_ASSIGN_OR_RETURN(auto cache, CacheReader::Open(state.cache));
    out = state.out.empty() ? DefaultIndexPath(cache->path()) : state.out;
    gallery = GalleryFromCache(*cache, options.matching.match_size, jobs);
  } else {
    if (state.out.empty() || state.root.empty()) {
      return UsageError("an index of --annotations needs --root DIR and --out FILE");
    }
    out = state.out;
    gallery = GalleryFromAnnotations(state.annotations, state.root, state.grid, QueryMaskOptions(),
                                     options.matching.match_size, jobs);
  }
  DMASK_RETURN_IF_ERROR(gallery.status());
  const int64_t masks = gallery->size();
  const std::string source = gallery->source_path, source_hash = gallery->source.ToHex();
  DMASK_ASSIGN_OR_RETURN(auto index, MaskIndex::Create(std::move(gallery).value(), options, jobs));
  DMASK_RETURN_IF_ERROR(index->Save(out));
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (state.json) {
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

struct RetrieveState {
  RetrieverOptions retriever;
  std::string mask, queries, category, sheet, view_prior;
  RetrievalRequest request;  // top_k, prior_weight
  std::vector<std::string> fine_caches;
  FineRerankOptions fine;
  bool json = false;
};

void BindRetrieve(Flags* flags, RetrieveState* state) {
  BindRetriever(flags, &state->retriever);
  flags->String("mask", &state->mask, "PNG", "one query")
      .String("queries", &state->queries, "LIST",
              "lines 'PNG [CATEGORY]' (the path may hold spaces); one JSON object per line out, "
              "in order")
      .String("category", &state->category, "C", "only models of this category")
      .Int("top", &state->request.top_k, 1, 1000,
           "hits to return; 'models' holds each model's best view")
      .Metavar("K")
      .String("view-prior", &state->view_prior, "TSV",
              "order views that match alike by how often the category is photographed from "
              "them (a camera table: dmask dataset stats --cameras-out; see dmask pose "
              "--view-prior)")
      .Double("prior-weight", &state->request.prior_weight, 0, 100,
              "the prior's weight against the matching score")
      .Metavar("W")
      .List("fine-cache", &state->fine_caches, "F[,F]",
            "rerank the best models on finer D-masks of the same models (e.g. dmask "
            "precompute --azimuth-bins 72 --elevation-bins 20 --size 64, one cache per camera "
            "distance, the usual one first; see docs/retrieval.md); 'models' then comes in "
            "that order")
      .Int("fine-candidates", &state->fine.candidates, 1, 100,
           "the index's best models reranked (as many are retrieved when --top is smaller, and "
           "--top returned)")
      .String("sheet", &state->sheet, "PNG",
              "a picture of the query beside its top hits (with --mask)")
      .Switch("json", &state->json, "print the result as JSON");
}

absl::Status RunRetrieve(const Args& args, RetrieveState& state) {
  DMASK_ASSIGN_OR_RETURN(const std::unique_ptr<Retriever> retriever,
                         OpenRetriever(state.retriever));
  const CacheReader* cache = retriever->cache.get();
  const Gallery& gallery = *retriever->gallery;
  const RetrieveFunction& retrieve = retriever->retrieve;
  if (state.mask.empty() == state.queries.empty()) {
    return UsageError("give either --mask PNG or --queries LIST");
  }
  RetrievalRequest request = state.request;
  ViewPrior prior;
  if (!state.view_prior.empty()) {
    DMASK_ASSIGN_OR_RETURN(prior, ViewPrior::Read(state.view_prior));
    request.view_prior = &prior;
  }
  QueryMaskOptions query_options;
  query_options.mask_size = cache ? cache->options().mask_size : query_options.mask_size;
  request.mask_size = query_options.mask_size;
  // --fine-cache F[,F...]: the best models reranked on finer D-masks.
  std::unique_ptr<FineReranker> fine;
  if (!state.fine_caches.empty()) {
    DMASK_ASSIGN_OR_RETURN(fine, FineReranker::Create(gallery, state.fine_caches, state.fine));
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

  if (!state.mask.empty()) {
    const std::string& category = state.category;
    DMASK_ASSIGN_OR_RETURN(const Answer found, answer(state.mask, category));
    if (!state.sheet.empty()) {
      DMASK_RETURN_IF_ERROR(WriteImage(
          state.sheet, RetrievalSheet(found.query, request.mask_size, found.result, gallery)));
    }
    if (state.json) {
      nlohmann::json json = {{"query", state.mask}, {"category", category}};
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
  std::ifstream list(state.queries);
  if (!list) {
    return absl::NotFoundError(absl::StrCat("cannot read query list '", state.queries, "'"));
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
       TakesOperands(BoundCommand<IndexState>(
           "dmask index build (--cache FILE | --annotations JSON --root DIR --out FILE) [--json]",
           "Builds a retrieval index (default FILE.index for a cache): the gallery's masks at\n"
           "R x R, a descriptor of each for the shortlist, and the identity of the source.\n",
           BindIndex, RunIndex))},
      {"retrieve",
       BoundCommand<RetrieveState>(
           "dmask retrieve (--cache FILE | --index FILE) (--mask PNG | --queries LIST) [--exact] "
           "[--category C] [--top 5] [--json]",
           "Finds the CAD models (and views) whose masks best explain an object mask: the mask\n"
           "is normalized like a D-mask (tight crop, centred square, area resampling; grey >= "
           "128\n"
           "is the object), then scored against gallery masks of the category by multi-scale\n"
           "template matching (normalized cross-correlation at the best scale and shift, in\n"
           "[0, 1], 1 = identical masks; comparable across queries).\n",
           BindRetrieve, RunRetrieve)},
  };
}

}  // namespace dmask
