// Render throughput of the D-mask renderer, against a bare loop of Embree
// 8-wide occlusion packets on exactly the same rays (and, through
// bench/open3d_raycast.py, Open3D's RaycastingScene on them too).
//
//   dmask_render_bench --library CATALOG.sh3f --model ID [--out-rays FILE]
//   dmask_render_bench --library L... [--threads N]        (whole libraries)
// Prints JSON.

#include <embree3/rtcore.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <limits>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "bench/bench_util.h"
#include "renderer/dmask_renderer.h"
#include "renderer/library.h"
#include "util/parallel.h"

namespace dmask {
namespace {

// The bare loop: the logged rays in W-wide coherent occlusion packets.
template <int W, typename Packet, typename Occluded>
int64_t BareLoop(const RayCaster& caster, const std::vector<float>& rays, Occluded occluded) {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  const size_t count = rays.size() / 6;
  alignas(64) int valid[W];
  Packet packet;
  int64_t hits = 0;
  for (size_t start = 0; start < count; start += W) {
    for (int k = 0; k < W; ++k) {
      const size_t index = std::min(start + k, count - 1);
      const float* ray = &rays[6 * index];
      valid[k] = start + k < count ? -1 : 0;
      packet.org_x[k] = ray[0];
      packet.org_y[k] = ray[1];
      packet.org_z[k] = ray[2];
      packet.dir_x[k] = ray[3];
      packet.dir_y[k] = ray[4];
      packet.dir_z[k] = ray[5];
      packet.tnear[k] = 0;
      packet.tfar[k] = std::numeric_limits<float>::infinity();
      packet.time[k] = 0;
      packet.mask[k] = 0xFFFFFFFFu;
      packet.id[k] = k;
      packet.flags[k] = 0;
    }
    occluded(valid, caster.scene(), &context, &packet);
    for (int k = 0; k < W && start + k < count; ++k) hits += packet.tfar[k] < 0 ? 1 : 0;
  }
  return hits;
}

int64_t BareLoop8(const RayCaster& caster, const std::vector<float>& rays) {
  return BareLoop<8, RTCRay8>(caster, rays, rtcOccluded8);
}

int64_t BareLoop16(const RayCaster& caster, const std::vector<float>& rays) {
  return BareLoop<16, RTCRay16>(caster, rays, rtcOccluded16);
}

// What Open3D 0.16's RaycastingScene does for cast_rays / test_occlusions:
// batches of single rays through Embree's stream API (rtcIntersect1M /
// rtcOccluded1M, incoherent context), on one thread. Open3D itself cannot be
// timed here: it sets ray.mask = 0, and Debian's Embree is built with ray
// masks on, so its rays hit nothing (bench/RESULTS.md). `mask` selects that
// broken setting (0) or a working one (~0u).
int64_t StreamLoop(const RayCaster& caster, const std::vector<float>& rays, bool intersect,
                   unsigned mask) {
  constexpr size_t kBatch = size_t{1} << 20;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  const size_t count = rays.size() / 6;
  std::vector<RTCRayHit> batch(std::min(count, kBatch));
  int64_t hits = 0;
  for (size_t start = 0; start < count; start += batch.size()) {
    const size_t size = std::min(batch.size(), count - start);
    for (size_t i = 0; i < size; ++i) {
      const float* ray = &rays[6 * (start + i)];
      RTCRayHit& item = batch[i];
      item.ray.org_x = ray[0];
      item.ray.org_y = ray[1];
      item.ray.org_z = ray[2];
      item.ray.dir_x = ray[3];
      item.ray.dir_y = ray[4];
      item.ray.dir_z = ray[5];
      item.ray.tnear = 0;
      item.ray.tfar = std::numeric_limits<float>::infinity();
      item.ray.time = 0;
      item.ray.mask = mask;
      item.ray.id = static_cast<unsigned>(i);
      item.ray.flags = 0;
      item.hit.geomID = RTC_INVALID_GEOMETRY_ID;
      item.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    }
    if (intersect) {
      rtcIntersect1M(caster.scene(), &context, batch.data(), static_cast<unsigned>(size),
                     sizeof(RTCRayHit));
      for (size_t i = 0; i < size; ++i) hits += batch[i].hit.geomID != RTC_INVALID_GEOMETRY_ID;
    } else {
      rtcOccluded1M(caster.scene(), &context, &batch[0].ray, static_cast<unsigned>(size),
                    sizeof(RTCRayHit));
      for (size_t i = 0; i < size; ++i) hits += batch[i].ray.tfar < 0 ? 1 : 0;
    }
  }
  return hits;
}

template <typename F>
double BestOf(int repeats, F&& body) {
  double best = 1e30;
  for (int r = 0; r < repeats; ++r) {
    const Clock::time_point start = Clock::now();
    body();
    best = std::min(best, Seconds(start));
  }
  return best;
}

int OneModel(const std::string& library_path, const std::string& id, const std::string& out_rays,
             int repeats) {
  auto library = Library::Open(library_path, LibraryOptions());
  if (!library.ok()) {
    std::cerr << library.status() << "\n";
    return 1;
  }
  const ModelSource* source = nullptr;
  for (const auto& model : (*library)->models()) {
    if (model.id == id) source = &model;
  }
  if (source == nullptr) {
    std::cerr << "no model " << id << "\n";
    return 1;
  }
  auto loaded = (*library)->Load(*source);
  if (!loaded.ok()) {
    std::cerr << loaded.status() << "\n";
    return 1;
  }
  auto caster = RayCaster::Create(loaded->mesh);
  const DMaskOptions options;
  std::vector<uint8_t> grid(options.grid_bytes());
  DMaskRenderer renderer(options);
  std::vector<float> rays;
  renderer.set_ray_log(&rays);
  renderer.RenderGrid(**caster, loaded->mesh, grid.data());
  renderer.set_ray_log(nullptr);
  const int64_t ray_count = static_cast<int64_t>(rays.size() / 6);

  // One thread each, the same rays: the renderer's whole grid against the
  // bare packet loop over its logged rays.
  // Interleaved, best of each, so that drift in machine load hits both alike.
  double render_seconds = 1e30, bare_seconds = 1e30;
  int64_t hits = 0;
  for (int r = 0; r < repeats; ++r) {
    render_seconds =
        std::min(render_seconds,
                 BestOf(1, [&] { renderer.RenderGrid(**caster, loaded->mesh, grid.data()); }));
    bare_seconds = std::min(bare_seconds, BestOf(1, [&] { hits = BareLoop8(**caster, rays); }));
  }
  const double bare16_seconds = BestOf(repeats, [&] { (void)BareLoop16(**caster, rays); });
  int64_t stream_hits = 0, masked_hits = 0;
  const double stream_occluded_seconds =
      BestOf(repeats, [&] { stream_hits = StreamLoop(**caster, rays, false, ~0u); });
  const double stream_intersect_seconds =
      BestOf(repeats, [&] { (void)StreamLoop(**caster, rays, true, ~0u); });
  (void)BestOf(1, [&] { masked_hits = StreamLoop(**caster, rays, true, 0u); });
  // All cores, across views.
  const int threads = HardwareThreads();
  std::vector<uint8_t> parallel_grid;
  const double parallel_seconds = BestOf(
      repeats, [&] { (void)RenderDMaskGrid(loaded->mesh, options, threads, &parallel_grid); });
  const double bvh_seconds = BestOf(repeats, [&] { (void)RayCaster::Create(loaded->mesh); });

  if (!out_rays.empty()) {
    std::ofstream out(out_rays, std::ios::binary);
    out.write(reinterpret_cast<const char*>(rays.data()),
              static_cast<std::streamsize>(rays.size() * sizeof(float)));
    std::ofstream mesh(out_rays + ".mesh", std::ios::binary);
    const uint64_t v = loaded->mesh.vertices.size(), t = loaded->mesh.triangles.size();
    mesh.write(reinterpret_cast<const char*>(&v), 8);
    mesh.write(reinterpret_cast<const char*>(&t), 8);
    mesh.write(reinterpret_cast<const char*>(loaded->mesh.vertices.data()),
               static_cast<std::streamsize>(v * 12));
    mesh.write(reinterpret_cast<const char*>(loaded->mesh.triangles.data()),
               static_cast<std::streamsize>(t * 12));
  }
  const nlohmann::json json = {
      {"model", id},
      {"triangles", loaded->stats.triangles},
      {"masks", options.grid.views()},
      {"rays", ray_count},
      {"rays_per_mask", ray_count / options.grid.views()},
      {"hits", hits},
      {"bvh_seconds", bvh_seconds},
      {"single_thread",
       {{"render_seconds", render_seconds},
        {"masks_per_second", options.grid.views() / render_seconds},
        {"rays_per_second", ray_count / render_seconds},
        {"bare_loop_seconds", bare_seconds},
        {"bare_loop_rays_per_second", ray_count / bare_seconds},
        {"render_vs_bare_loop", bare_seconds / render_seconds},
        {"bare_loop_16_wide_rays_per_second", ray_count / bare16_seconds},
        {"open3d_method_occluded_rays_per_second", ray_count / stream_occluded_seconds},
        {"open3d_method_intersect_rays_per_second", ray_count / stream_intersect_seconds},
        {"open3d_method_hits", stream_hits},
        {"open3d_method_hits_with_mask_0", masked_hits}}},
      {"all_cores",
       {{"threads", threads},
        {"render_seconds", parallel_seconds},
        {"masks_per_second", options.grid.views() / parallel_seconds},
        {"rays_per_second", ray_count / parallel_seconds}}},
  };
  std::cout << json.dump(2) << "\n";
  return 0;
}

int WholeLibraries(const std::vector<std::string>& paths, int threads,
                   const RayCasterOptions& caster_options) {
  std::vector<std::unique_ptr<Library>> libraries;
  struct Item {
    const Library* library;
    const ModelSource* model;
  };
  std::vector<Item> items;
  for (const std::string& path : paths) {
    auto library = Library::Open(path, LibraryOptions());
    if (!library.ok()) {
      std::cerr << library.status() << "\n";
      return 1;
    }
    for (const auto& model : (*library)->models()) items.push_back({library->get(), &model});
    libraries.push_back(std::move(library).value());
  }
  // Load everything first: this measures rendering, not parsing.
  std::vector<LoadedModel> models(items.size());
  std::vector<uint8_t> ok(items.size(), 0);
  ParallelFor(static_cast<int64_t>(items.size()), threads, [&](int64_t i, int) {
    auto loaded = items[static_cast<size_t>(i)].library->Load(*items[static_cast<size_t>(i)].model);
    if (loaded.ok()) {
      models[static_cast<size_t>(i)] = std::move(loaded).value();
      ok[static_cast<size_t>(i)] = 1;
    }
  });
  const DMaskOptions options;
  std::vector<std::unique_ptr<DMaskRenderer>> renderers;
  renderers.reserve(static_cast<size_t>(threads));
  for (int t = 0; t < threads; ++t) renderers.push_back(std::make_unique<DMaskRenderer>(options));
  std::vector<double> bvh(static_cast<size_t>(threads), 0.0);
  int64_t triangles = 0, rendered = 0;
  for (size_t i = 0; i < items.size(); ++i) {
    if (ok[i]) {
      triangles += models[i].stats.triangles;
      ++rendered;
    }
  }
  const Clock::time_point start = Clock::now();
  ParallelFor(static_cast<int64_t>(items.size()), threads, [&](int64_t i, int worker) {
    if (!ok[static_cast<size_t>(i)]) return;
    const LoadedModel& model = models[static_cast<size_t>(i)];
    const Clock::time_point bvh_start = Clock::now();
    auto caster = RayCaster::Create(model.mesh, caster_options);
    bvh[static_cast<size_t>(worker)] += Seconds(bvh_start);
    std::vector<uint8_t> grid(options.grid_bytes());
    renderers[static_cast<size_t>(worker)]->RenderGrid(**caster, model.mesh, grid.data());
  });
  const double seconds = Seconds(start);
  int64_t rays = 0, masks = 0;
  for (const auto& renderer : renderers) {
    rays += renderer->counters().rays;
    masks += renderer->counters().views;
  }
  double bvh_total = 0;
  for (double b : bvh) bvh_total += b;
  const nlohmann::json json = {{"models", rendered},
                               {"triangles", triangles},
                               {"threads", threads},
                               {"masks", masks},
                               {"rays", rays},
                               {"seconds", seconds},
                               {"bvh_seconds_summed", bvh_total},
                               {"masks_per_second", masks / seconds},
                               {"rays_per_second", rays / seconds}};
  std::cout << json.dump(2) << "\n";
  return 0;
}

}  // namespace
}  // namespace dmask

int main(int argc, char** argv) try {
  std::vector<std::string> libraries;
  std::string model, out_rays;
  int threads = dmask::HardwareThreads();
  int repeats = 5;
  dmask::RayCasterOptions caster_options;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto next = [&]() -> std::string { return i + 1 < argc ? argv[++i] : ""; };
    if (arg == "--library") {
      libraries.push_back(next());
    } else if (arg == "--model") {
      model = next();
    } else if (arg == "--out-rays") {
      out_rays = next();
    } else if (arg == "--threads") {
      threads = std::stoi(next());
    } else if (arg == "--build-quality") {
      const std::string quality = next();
      using Quality = dmask::RayCasterOptions::BuildQuality;
      caster_options.build_quality = quality == "low"    ? Quality::kLow
                                     : quality == "high" ? Quality::kHigh
                                                         : Quality::kMedium;
    } else if (arg == "--repeats") {
      repeats = std::stoi(next());
    } else {
      std::cerr << "usage: dmask_render_bench --library L... [--model ID [--out-rays F]]"
                   " [--threads N] [--repeats N] [--build-quality low|medium|high]\n";
      return 2;
    }
  }
  if (libraries.empty()) return 2;
  if (!model.empty()) return dmask::OneModel(libraries[0], model, out_rays, repeats);
  return dmask::WholeLibraries(libraries, threads, caster_options);
} catch (const std::exception& error) {
  std::cerr << "dmask_render_bench: " << error.what() << "\n";
  return 2;
}
