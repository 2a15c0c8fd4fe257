#include "index/gallery.h"

#include <map>
#include <mutex>
#include <set>

#include "absl/strings/str_cat.h"
#include "dataset/pix3d.h"
#include "index/template_matcher.h"
#include "util/file.h"
#include "util/parallel.h"
#include "util/status.h"

namespace dmask {
namespace {

absl::Status CheckMatchSize(int match_size) {
  TemplateMatchOptions options;
  options.match_size = match_size;
  return options.Check();
}

}  // namespace

std::vector<std::string> Gallery::Categories() const {
  std::set<std::string> categories;
  for (const GalleryModel& model : models) categories.insert(model.category);
  return {categories.begin(), categories.end()};
}

absl::StatusOr<Gallery> GalleryFromCache(const CacheReader& cache, int match_size, int threads) {
  DMASK_RETURN_IF_ERROR(CheckMatchSize(match_size));
  Gallery gallery;
  gallery.match_size = match_size;
  gallery.grid = cache.options().grid;
  gallery.source = cache.content_hash();
  gallery.source_path = cache.path();
  const int views = gallery.grid.views();
  for (int64_t model = 0; model < cache.model_count(); ++model) {
    gallery.models.push_back({cache.model(model).id, cache.model(model).category});
    for (int view = 0; view < views; ++view) {
      gallery.entries.push_back({static_cast<int32_t>(model),
                                 static_cast<int16_t>(view / gallery.grid.elevation_bins),
                                 static_cast<int16_t>(view % gallery.grid.elevation_bins)});
    }
  }
  gallery.rows.resize(gallery.entries.size() * static_cast<size_t>(match_size));
  std::mutex failure_mutex;
  absl::Status failure;
  ParallelFor(cache.model_count(), threads, [&](int64_t model, int) {
    auto grid = cache.Grid(model);
    if (!grid.ok()) {
      std::lock_guard<std::mutex> lock(failure_mutex);
      failure = grid.status();
      return;
    }
    for (int view = 0; view < views; ++view) {
      ReduceMaskRows(*grid + cache.options().mask_bytes() * static_cast<size_t>(view),
                     cache.options().mask_size, match_size,
                     gallery.MutableRows(model * views + view));
    }
  });
  DMASK_RETURN_IF_ERROR(failure);
  return gallery;
}

absl::StatusOr<Gallery> GalleryFromAnnotations(const std::string& annotation_path,
                                               const std::string& root, const GridSpec& grid,
                                               const QueryMaskOptions& mask_options, int match_size,
                                               int threads) {
  DMASK_RETURN_IF_ERROR(CheckMatchSize(match_size));
  DMASK_RETURN_IF_ERROR(grid.Check());
  DMASK_RETURN_IF_ERROR(mask_options.Check());
  DMASK_ASSIGN_OR_RETURN(const std::string annotation, ReadFile(annotation_path));
  DMASK_ASSIGN_OR_RETURN(const std::vector<Pix3dSample> samples,
                         ParsePix3dAnnotations(annotation, annotation_path));
  if (samples.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(annotation_path, " has no annotations"));
  }
  Gallery gallery;
  gallery.match_size = match_size;
  gallery.grid = grid;
  gallery.source_path = annotation_path;
  std::map<std::string, int32_t> model_of_id;
  for (const Pix3dSample& sample : samples) {
    auto [found, added] = model_of_id.emplace(sample.model, gallery.models.size());
    if (added) {
      gallery.models.push_back({sample.model, sample.category});
    } else if (gallery.models[found->second].category != sample.category) {
      return absl::InvalidArgumentError(absl::StrCat(annotation_path, ": model '", sample.model,
                                                     "' is annotated with two categories"));
    }
    gallery.entries.push_back(
        {found->second, static_cast<int16_t>(grid.AzimuthBin(sample.angles.azimuth_deg)),
         static_cast<int16_t>(grid.ElevationBin(sample.angles.elevation_deg))});
  }
  gallery.rows.resize(gallery.entries.size() * static_cast<size_t>(match_size));
  // The source hash covers the annotation and every mask file, in order.
  std::vector<Hash128> mask_hashes(samples.size());
  std::mutex failure_mutex;
  absl::Status failure;
  ParallelFor(static_cast<int64_t>(samples.size()), threads, [&](int64_t i, int) {
    const std::string path = absl::StrCat(root, "/", samples[static_cast<size_t>(i)].mask);
    auto bytes = ReadFile(path, mask_options.max_file_bytes);
    absl::StatusOr<std::vector<uint8_t>> packed =
        bytes.ok() ? DecodeAndNormalizeMask(*bytes, path, mask_options)
                   : absl::StatusOr<std::vector<uint8_t>>(bytes.status());
    if (!packed.ok()) {
      std::lock_guard<std::mutex> lock(failure_mutex);
      if (failure.ok()) failure = packed.status();
      return;
    }
    Hasher128 hasher;
    hasher.Update(*bytes);
    mask_hashes[static_cast<size_t>(i)] = hasher.Finish();
    ReduceMaskRows(packed->data(), mask_options.mask_size, match_size, gallery.MutableRows(i));
  });
  DMASK_RETURN_IF_ERROR(failure);
  Hasher128 source;
  source.Update(annotation);
  for (const Hash128& hash : mask_hashes) source.UpdatePod(hash);
  source.UpdatePod(grid.azimuth_bins);
  source.UpdatePod(grid.elevation_bins);
  gallery.source = source.Finish();
  return gallery;
}

}  // namespace dmask
