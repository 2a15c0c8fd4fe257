// First retrieval benchmark: silhouettes of catalog models rendered at
// off-grid views drawn from the real Pix3D poses, degraded like a detector's
// masks at four levels, then retrieved with the index and (optionally) the
// exact search, both with the category given; the index also without it.
//
//   dmask_retrieval_bench --cache C --index I --query-library L...
//       --pix3d ../shared/pix3d/pix3d_s1_test.json [--per-level N] [--seed S] [--exact]
// Prints a Markdown table and, with --json-out F, writes the raw figures.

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

#include "cache/cache.h"
#include "index/exact_retrieval.h"
#include "index/mask_index.h"
#include "index/query_mask.h"
#include "renderer/library.h"
#include "renderer/raycaster.h"

namespace dmask {
namespace {

using Clock = std::chrono::steady_clock;

struct Level {
  std::string name;
  int noise_px;          // boundary noise amplitude
  int morph_px;          // erosion or dilation radius, chosen at random
  double occlusion_low;  // fraction of the object cut away by an occluder
  double occlusion_high;
  double truncation_prob;  // chance that the image border cuts 10-20 %
};

const std::vector<Level>& Levels() {
  static const auto* const kLevels = new std::vector<Level>{
      {"clean", 0, 0, 0, 0, 0},
      {"light", 1, 1, 0, 0, 0},
      {"medium", 2, 2, 0.10, 0.20, 0},
      {"heavy", 3, 3, 0.20, 0.30, 0.5},
  };
  return *kLevels;
}

// Removes the fraction `fraction` of the object beyond a line of direction
// `angle` (an occluder's edge, or the image border when axis-aligned).
void CutAway(cv::Mat1b* mask, double fraction, double angle) {
  std::vector<cv::Point> points;
  cv::findNonZero(*mask, points);
  if (points.empty() || fraction <= 0) return;
  const double dx = std::cos(angle), dy = std::sin(angle);
  std::vector<double> along;
  along.reserve(points.size());
  for (const cv::Point& p : points) along.push_back(p.x * dx + p.y * dy);
  std::vector<double> sorted = along;
  const size_t cut = static_cast<size_t>((1.0 - fraction) * static_cast<double>(sorted.size()));
  std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(cut), sorted.end());
  const double threshold = sorted[cut];
  for (size_t i = 0; i < points.size(); ++i) {
    if (along[i] >= threshold) (*mask)(points[i]) = 0;
  }
}

cv::Mat1b Degrade(const cv::Mat1b& silhouette, const Level& level, std::mt19937* random) {
  cv::Mat1b mask = silhouette.clone();
  std::uniform_real_distribution<double> unit(0, 1);
  if (level.noise_px > 0) {
    // A smooth random field added to a blurred mask, thresholded: a ragged
    // boundary that moves by about noise_px.
    cv::Mat1f noise(mask.size());
    cv::randn(noise, 0, 1);
    cv::GaussianBlur(noise, noise, cv::Size(0, 0), 2.0);
    cv::normalize(noise, noise, -1, 1, cv::NORM_MINMAX);
    cv::Mat1f soft;
    mask.convertTo(soft, CV_32F, 1.0 / 255);
    cv::GaussianBlur(soft, soft, cv::Size(0, 0), level.noise_px);
    soft += 0.35f * noise;
    mask = soft > 0.5f;
  }
  if (level.morph_px > 0) {
    const int radius = 1 + static_cast<int>(unit(*random) * level.morph_px);
    const cv::Mat kernel =
        cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * radius + 1, 2 * radius + 1));
    if (unit(*random) < 0.5) {
      cv::erode(mask, mask, kernel);
    } else {
      cv::dilate(mask, mask, kernel);
    }
  }
  if (level.occlusion_high > 0) {
    const double fraction =
        level.occlusion_low + unit(*random) * (level.occlusion_high - level.occlusion_low);
    CutAway(&mask, fraction, unit(*random) * 2 * M_PI);
  }
  if (unit(*random) < level.truncation_prob) {
    const int side = static_cast<int>(unit(*random) * 4);
    CutAway(&mask, 0.10 + 0.10 * unit(*random), side * M_PI / 2);
  }
  return mask;
}

double Percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0;
  std::sort(values.begin(), values.end());
  return values[std::min(values.size() - 1, static_cast<size_t>(p * values.size()))];
}

struct Tally {
  int queries = 0, top1 = 0, top5 = 0, view = 0, category = 0;
  std::vector<double> milliseconds;

  void Add(const RetrievalResult& result, const std::string& id, const std::string& category,
           double azimuth, const GridSpec& grid, double ms) {
    ++queries;
    milliseconds.push_back(ms);
    if (!result.hits.empty() && result.hits[0].category == category) ++this->category;
    for (size_t i = 0; i < result.per_model.size() && i < 5; ++i) {
      if (result.per_model[i].model_id != id) continue;
      if (i == 0) ++top1;
      ++top5;
      if (grid.AzimuthCorrect(azimuth, result.per_model[i].azimuth_bin)) ++view;
    }
  }
  nlohmann::json Json() const {
    auto rate = [this](int n) { return queries > 0 ? 100.0 * n / queries : 0.0; };
    return {{"queries", queries},
            {"instance_top1", rate(top1)},
            {"instance_top5", rate(top5)},
            {"view_accuracy", rate(view)},
            {"category_top1", rate(category)},
            {"p50_ms", Percentile(milliseconds, 0.5)},
            {"p99_ms", Percentile(milliseconds, 0.99)}};
  }
};

int Run(int argc, char** argv) {
  std::string cache_path, index_path, pix3d_path, json_out;
  std::vector<std::string> query_libraries;
  int per_level = 20;
  unsigned seed = 1;
  bool exact = false;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto next = [&]() -> std::string { return i + 1 < argc ? argv[++i] : ""; };
    if (arg == "--cache")
      cache_path = next();
    else if (arg == "--index")
      index_path = next();
    else if (arg == "--pix3d")
      pix3d_path = next();
    else if (arg == "--query-library")
      query_libraries.push_back(next());
    else if (arg == "--per-level")
      per_level = std::stoi(next());
    else if (arg == "--seed")
      seed = static_cast<unsigned>(std::stoul(next()));
    else if (arg == "--exact")
      exact = true;
    else if (arg == "--json-out")
      json_out = next();
    else {
      std::cerr << "unknown argument " << arg << "\n";
      return 2;
    }
  }
  auto cache = CacheReader::Open(cache_path);
  if (!cache.ok()) {
    std::cerr << cache.status() << "\n";
    return 1;
  }
  auto index = MaskIndex::Load(index_path.empty() ? DefaultIndexPath(cache_path) : index_path,
                               **cache, MaskIndexOptions());
  if (!index.ok()) {
    std::cerr << index.status() << "\n";
    return 1;
  }
  // Real camera angles of the Pix3D S1 test split.
  std::ifstream pix3d_file(pix3d_path);
  if (!pix3d_file) {
    std::cerr << "cannot read " << pix3d_path << "\n";
    return 1;
  }
  std::vector<ViewAngles> poses;
  const nlohmann::json pix3d = nlohmann::json::parse(pix3d_file);
  for (const auto& annotation : pix3d["annotations"]) {
    Eigen::Matrix3d rotation;
    Eigen::Vector3d translation;
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) rotation(r, c) = annotation["rot_mat"][r][c].get<double>();
      translation[r] = annotation["trans_mat"][r].get<double>();
    }
    poses.push_back(AnglesFromExtrinsics(rotation, translation));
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
  if (models.empty() || poses.empty()) {
    std::cerr << "no query models or no poses\n";
    return 1;
  }
  std::mt19937 random(seed);
  std::uniform_real_distribution<double> unit(0, 1);
  const GridSpec& grid = (*cache)->options().grid;
  QueryMaskOptions query_options;
  query_options.mask_size = (*cache)->options().mask_size;
  nlohmann::json report = nlohmann::json::object();
  std::cout << "| level | method | queries | top-1 | top-5 | view acc. | category top-1 | p50 ms | "
               "p99 ms |\n|---|---|---|---|---|---|---|---|---|\n";
  for (const Level& level : Levels()) {
    Tally indexed, indexed_no_category, brute;
    for (int q = 0; q < per_level; ++q) {
      const QueryModel& query = models[random() % models.size()];
      const ViewAngles pose = poses[random() % poses.size()];
      const double inplane = -10 + 20 * unit(random);
      const double distance = 1.8 + 2.2 * unit(random);
      const double fov = 35 + 30 * unit(random);
      auto images = query.caster->Render(
          CameraFrame::Spec(pose.azimuth_deg, pose.elevation_deg, distance, inplane),
          Intrinsics::FromVerticalFov(fov, 512, 512), false);
      if (!images.ok()) continue;
      const cv::Mat1b degraded = Degrade(images->silhouette, level, &random);
      auto packed = NormalizeMask(degraded, query_options);
      if (!packed.ok()) continue;  // degraded to nothing
      RetrievalRequest request;
      request.packed_query = packed->data();
      request.category = query.category;
      auto time = [](const auto& body) {
        const Clock::time_point start = Clock::now();
        auto result = body();
        return std::make_pair(
            std::move(result),
            std::chrono::duration<double, std::milli>(Clock::now() - start).count());
      };
      auto [with_category, ms] = time([&] { return (*index)->Retrieve(request); });
      if (with_category.ok()) {
        indexed.Add(*with_category, query.id, query.category, pose.azimuth_deg, grid, ms);
      }
      RetrievalRequest open = request;
      open.category.clear();
      auto [without, ms_without] = time([&] { return (*index)->Retrieve(open); });
      if (without.ok()) {
        indexed_no_category.Add(*without, query.id, query.category, pose.azimuth_deg, grid,
                                ms_without);
      }
      if (exact) {
        auto [reference, ms_exact] =
            time([&] { return RetrieveExact(**cache, request, TemplateMatchOptions(), 2); });
        if (reference.ok()) {
          brute.Add(*reference, query.id, query.category, pose.azimuth_deg, grid, ms_exact);
        }
      }
    }
    auto row = [&](const std::string& method, const Tally& tally) {
      const nlohmann::json json = tally.Json();
      report[level.name][method] = json;
      std::printf("| %s | %s | %d | %.1f | %.1f | %.1f | %.1f | %.1f | %.1f |\n",
                  level.name.c_str(), method.c_str(), tally.queries,
                  json["instance_top1"].get<double>(), json["instance_top5"].get<double>(),
                  json["view_accuracy"].get<double>(), json["category_top1"].get<double>(),
                  json["p50_ms"].get<double>(), json["p99_ms"].get<double>());
      std::fflush(stdout);
    };
    row("index", indexed);
    row("index, no category", indexed_no_category);
    if (exact) row("exact", brute);
  }
  if (!json_out.empty()) std::ofstream(json_out) << report.dump(2) << "\n";
  return 0;
}

}  // namespace
}  // namespace dmask

int main(int argc, char** argv) try {
  return dmask::Run(argc, argv);
} catch (const std::exception& error) {
  std::cerr << "dmask_retrieval_bench: " << error.what() << "\n";
  return 2;
}
