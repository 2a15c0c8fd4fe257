// Retrieval benchmark: silhouettes of catalog models rendered at off-grid
// views drawn from the real Pix3D poses, with random distance, focal length
// and in-plane rotation, degraded like a detector's masks at four levels,
// then retrieved by every method on the same queries: the exact search (the
// paper's brute-force template matching), the index (shortlist + template
// matching) with its default search and with the other search backends
// (FLANN k-d trees, FAISS HNSW and flat) on the same descriptors and
// shortlist size.
// With --study, index variants (descriptors, PCA, shortlist sizes) are
// measured too, each with an exact nearest-neighbour shortlist, to choose the
// defaults. Timed queries run on one thread each.
//
//   dmask_retrieval_bench --cache C --query-library L... --pix3d P
//       [--per-level N] [--seed S] [--study] [--json-out F] [--sheet-out PNG]
// Prints Markdown tables; --json-out writes the raw figures, --sheet-out a
// picture of the index's answers to the first queries of each level.

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <random>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "bench/bench_util.h"
#include "cache/cache.h"
#include "cache/export.h"
#include "codec/image_io.h"
#include "dataset/mask_degradation.h"
#include "dataset/pix3d.h"
#include "index/exact_retrieval.h"
#include "index/gallery.h"
#include "index/mask_index.h"
#include "index/query_mask.h"
#include "index/retrieval_sheet.h"
#include "renderer/library.h"
#include "renderer/raycaster.h"

namespace dmask {
namespace {

using Clock = std::chrono::steady_clock;

struct Query {
  std::vector<uint8_t> packed;
  std::string id, category;
  double azimuth = 0;
};

struct Tally {
  int queries = 0, top1 = 0, top5 = 0, view = 0, category = 0, agree = 0, in_shortlist = 0;
  std::vector<double> milliseconds, milliseconds_open;

  void Add(const RetrievalResult& with_category, const RetrievalResult& without, const Query& query,
           const GridSpec& grid, const RetrievalResult& exact) {
    ++queries;
    if (!without.hits.empty() && without.hits[0].category == query.category) ++category;
    if (!with_category.per_model.empty() && !exact.per_model.empty() &&
        with_category.per_model[0].model_id == exact.per_model[0].model_id) {
      ++agree;
    }
    for (size_t i = 0; i < with_category.per_model.size() && i < 5; ++i) {
      if (with_category.per_model[i].model_id != query.id) continue;
      if (i == 0) ++top1;
      ++top5;
      if (grid.AzimuthCorrect(query.azimuth, with_category.per_model[i].azimuth_bin)) ++view;
    }
  }
  nlohmann::json Json() const {
    auto rate = [this](int n) { return queries > 0 ? 100.0 * n / queries : 0.0; };
    return {{"queries", queries},
            {"instance_top1", rate(top1)},
            {"instance_top5", rate(top5)},
            {"view_accuracy", rate(view)},
            {"category_top1", rate(category)},
            {"agrees_with_exact_top1", rate(agree)},
            {"exact_top1_in_shortlist", rate(in_shortlist)},
            {"p50_ms", Percentile(milliseconds, 0.5)},
            {"p99_ms", Percentile(milliseconds, 0.99)},
            {"p50_ms_all_categories", Percentile(milliseconds_open, 0.5)},
            {"p99_ms_all_categories", Percentile(milliseconds_open, 0.99)}};
  }
};

template <typename Body>
auto Timed(const Body& body, double* milliseconds) {
  const Clock::time_point start = Clock::now();
  auto result = body();
  *milliseconds = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
  return result;
}

struct Method {
  std::string name;
  MaskIndexOptions options;
  std::unique_ptr<MaskIndex> index;  // null: the exact search
  double build_seconds = 0;
};

int Run(int argc, char** argv) {
  const Args args = ParseArgsOrExit(
      argc, argv, {"cache", "pix3d", "query-library", "per-level", "seed", "json-out", "sheet-out"},
      {"study"});
  const std::string cache_path = args.Get("cache"), pix3d_path = args.Get("pix3d");
  const std::string json_out = args.Get("json-out"), sheet_out = args.Get("sheet-out");
  const std::vector<std::string> query_libraries = args.GetAll("query-library");
  const int per_level = OrExit(args.GetInt("per-level", 100, 1, 1000000));
  const unsigned seed = static_cast<unsigned>(OrExit(args.GetInt("seed", 1, 0, 1 << 30)));
  const bool study = args.Has("study");
  auto cache = CacheReader::Open(cache_path);
  if (!cache.ok()) {
    std::cerr << cache.status() << "\n";
    return 1;
  }
  auto samples = ReadPix3dAnnotations(pix3d_path);
  if (!samples.ok() || samples->empty()) {
    std::cerr << (samples.ok() ? "no annotations" : samples.status().ToString()) << "\n";
    return 1;
  }
  // Query models: those of the query libraries that the cache holds.
  struct QueryModel {
    std::string id, category;
    LoadedModel model;
    std::unique_ptr<RayCaster> caster;
  };
  std::vector<QueryModel> models;
  for (const std::string& path : query_libraries) {
    auto library = Library::Open(path, LibraryOptions());
    if (!library.ok()) {
      std::cerr << library.status() << "\n";
      return 1;
    }
    for (const ModelSource& source : (*library)->models()) {
      if (!(*cache)->Find(source.id)) continue;
      auto loaded = (*library)->Load(source);
      if (!loaded.ok()) continue;
      QueryModel query{source.id, source.category, std::move(loaded).value(), nullptr};
      auto caster = RayCaster::Create(query.model.mesh);
      if (!caster.ok()) continue;
      query.caster = std::move(caster).value();
      models.push_back(std::move(query));
    }
  }
  if (models.empty()) {
    std::cerr << "none of the query libraries' models is in the cache\n";
    return 1;
  }

  // Methods, all over the same gallery.
  const Clock::time_point gallery_start = Clock::now();
  auto gallery = GalleryFromCache(**cache, TemplateMatchOptions().match_size, 2);
  if (!gallery.ok()) {
    std::cerr << gallery.status() << "\n";
    return 1;
  }
  const double gallery_seconds =
      std::chrono::duration<double>(Clock::now() - gallery_start).count();
  std::vector<Method> methods;
  methods.push_back({"exact", MaskIndexOptions(), nullptr, 0});
  methods.push_back({"index", MaskIndexOptions(), nullptr, 0});
  for (const std::string backend : {"flann-kdtree", "faiss-hnsw", "faiss-flat"}) {
    MaskIndexOptions options;
    options.search.backend = backend;
    methods.push_back({"index, " + backend, options, nullptr, 0});
  }
  if (study) {
    for (const DescriptorKind kind : {DescriptorKind::kArea, DescriptorKind::kDistance}) {
      for (const int pca : {0, 32}) {
        for (const int shortlist : {64, 32, 16}) {
          MaskIndexOptions variant;
          variant.descriptor.kind = kind;
          variant.descriptor.pca_dims = pca;
          variant.search.backend = "faiss-flat";
          variant.shortlist = shortlist;
          methods.push_back({"study: " + DescriptorKindName(kind) + ", pca " + std::to_string(pca) +
                                 ", exact NN, shortlist " + std::to_string(shortlist),
                             variant, nullptr, 0});
        }
      }
    }
  }
  nlohmann::json report = nlohmann::json::object();
  std::cout << "gallery: " << gallery->size() << " masks, " << gallery->models.size()
            << " models, made in " << gallery_seconds << " s\n\n"
            << "| method | build s | descriptors + search MiB |\n|---|---|---|\n";
  for (Method& method : methods) {
    if (method.name == "exact") continue;
    const Clock::time_point start = Clock::now();
    auto index = MaskIndex::Create(*gallery, method.options, 2);
    if (!index.ok()) {
      std::cerr << method.name << ": " << index.status() << "\n";
      return 1;
    }
    method.index = std::move(index).value();
    method.build_seconds = std::chrono::duration<double>(Clock::now() - start).count();
    const double mib = static_cast<double>(method.index->search_bytes()) / (1 << 20);
    std::printf("| %s | %.2f | %.1f |\n", method.name.c_str(), method.build_seconds, mib);
    report["build"][method.name] = {{"seconds", method.build_seconds}, {"search_mib", mib}};
  }
  std::printf("\ngallery masks at %d x %d: %.1f MiB\n\n", gallery->match_size, gallery->match_size,
              static_cast<double>(gallery->rows.size() * sizeof(uint64_t)) / (1 << 20));

  std::mt19937 random(seed);
  std::uniform_real_distribution<double> unit(0, 1);
  const GridSpec& grid = (*cache)->options().grid;
  QueryMaskOptions query_options;
  query_options.mask_size = (*cache)->options().mask_size;
  const TemplateMatchOptions matching;
  std::cout << "| level | method | queries | top-1 | top-5 | view acc. | category top-1 | "
               "= exact top-1 | exact top-1 in shortlist | p50 ms | p99 ms | p50 ms all | "
               "p99 ms all |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  std::vector<cv::Mat3b> sheets;
  for (const MaskDegradation& level : RetrievalQueryLevels()) {
    std::vector<Query> queries;
    while (static_cast<int>(queries.size()) < per_level) {
      const QueryModel& model = models[random() % models.size()];
      const ViewAngles pose = (*samples)[random() % samples->size()].angles;
      const double inplane = -10 + 20 * unit(random);
      const double distance = 1.8 + 2.2 * unit(random);
      const double fov = 35 + 30 * unit(random);
      auto images = model.caster->Render(
          CameraFrame::Spec(pose.azimuth_deg, pose.elevation_deg, distance, inplane),
          Intrinsics::FromVerticalFov(fov, 512, 512), false);
      if (!images.ok()) continue;
      auto packed = NormalizeMask(DegradeMask(images->silhouette, level, &random), query_options);
      if (!packed.ok()) continue;  // degraded to nothing
      queries.push_back({std::move(packed).value(), model.id, model.category, pose.azimuth_deg});
    }
    // The exact answers first: every method is compared with them.
    std::vector<RetrievalResult> exact(queries.size());
    std::vector<ScoredEntry> exact_best(queries.size());
    for (Method& method : methods) {
      Tally tally;
      for (size_t q = 0; q < queries.size(); ++q) {
        RetrievalRequest request;
        request.packed_query = queries[q].packed.data();
        request.mask_size = query_options.mask_size;
        request.category = queries[q].category;
        RetrievalRequest open = request;
        open.category.clear();
        double ms = 0, ms_open = 0;
        absl::StatusOr<RetrievalResult> with_category, without;
        if (method.index == nullptr) {
          with_category = Timed([&] { return RetrieveExact(*gallery, request, matching, 1); }, &ms);
          without = Timed([&] { return RetrieveExact(*gallery, open, matching, 1); }, &ms_open);
          if (with_category.ok()) exact[q] = *with_category;
        } else {
          with_category = Timed([&] { return method.index->Retrieve(request); }, &ms);
          without = Timed([&] { return method.index->Retrieve(open); }, &ms_open);
        }
        if (!with_category.ok() || !without.ok()) {
          std::cerr << method.name << ": " << with_category.status() << without.status() << "\n";
          return 1;
        }
        tally.milliseconds.push_back(ms);
        tally.milliseconds_open.push_back(ms_open);
        tally.Add(*with_category, *without, queries[q], grid, exact[q]);
        if (!sheet_out.empty() && method.name == "index" && q < 3) {
          cv::Mat3b sheet = RetrievalSheet(queries[q].packed, request.mask_size, *with_category,
                                           *gallery, queries[q].id);
          cv::putText(sheet, level.name, cv::Point(4, sheet.rows - 4), cv::FONT_HERSHEY_SIMPLEX,
                      0.35, cv::Scalar(120, 200, 255), 1, cv::LINE_AA);
          sheets.push_back(sheet);
        }
        if (method.index != nullptr && !exact[q].hits.empty()) {
          // Is the exact search's best entry in the shortlist?
          const RetrievalHit& best = exact[q].hits[0];
          auto shortlist = method.index->Shortlist(request);
          for (const int64_t entry : shortlist.ok() ? *shortlist : std::vector<int64_t>()) {
            const GalleryEntry& e = gallery->entries[static_cast<size_t>(entry)];
            if (e.model == best.model && e.azimuth_bin == best.azimuth_bin &&
                e.elevation_bin == best.elevation_bin) {
              ++tally.in_shortlist;
              break;
            }
          }
        }
      }
      const nlohmann::json json = tally.Json();
      report["levels"][level.name][method.name] = json;
      std::printf(
          "| %s | %s | %d | %.1f | %.1f | %.1f | %.1f | %.1f | %s | %.3f | %.3f | %.3f | "
          "%.3f |\n",
          level.name.c_str(), method.name.c_str(), tally.queries,
          json["instance_top1"].get<double>(), json["instance_top5"].get<double>(),
          json["view_accuracy"].get<double>(), json["category_top1"].get<double>(),
          json["agrees_with_exact_top1"].get<double>(),
          method.index ? absl::StrCat(json["exact_top1_in_shortlist"].get<double>()).c_str() : "",
          json["p50_ms"].get<double>(), json["p99_ms"].get<double>(),
          json["p50_ms_all_categories"].get<double>(), json["p99_ms_all_categories"].get<double>());
      std::fflush(stdout);
    }
  }
  if (!json_out.empty()) std::ofstream(json_out) << report.dump(2) << "\n";
  if (!sheets.empty()) {
    cv::Mat3b stacked;
    cv::vconcat(sheets, stacked);
    if (absl::Status status = WriteImage(sheet_out, stacked); !status.ok()) {
      std::cerr << status << "\n";
      return 1;
    }
  }
  return 0;
}

}  // namespace
}  // namespace dmask

int main(int argc, char** argv) { return dmask::RunReportingExceptions(argc, argv, dmask::Run); }
