#include "pose/symmetry.h"

#include "renderer/mask.h"
#include "util/status.h"

namespace dmask {

absl::StatusOr<std::vector<double>> SilhouetteSymmetries(const CacheReader& cache, int64_t model) {
  const GridSpec& grid = cache.options().grid;
  const size_t bytes = static_cast<size_t>(cache.options().mask_bytes());
  std::vector<const uint8_t*> masks(static_cast<size_t>(grid.views()));
  for (int view = 0; view < grid.views(); ++view) {
    DMASK_ASSIGN_OR_RETURN(masks[static_cast<size_t>(view)], cache.Mask(model, view));
  }
  std::vector<double> turns;
  for (int k = 1; k < grid.azimuth_bins; ++k) {
    double sum = 0;
    for (int a = 0; a < grid.azimuth_bins; ++a) {
      for (int e = 0; e < grid.elevation_bins; ++e) {
        sum += PackedMaskIou(
            masks[static_cast<size_t>(grid.ViewIndex(a, e))],
            masks[static_cast<size_t>(grid.ViewIndex((a + k) % grid.azimuth_bins, e))], bytes);
      }
    }
    if (sum / grid.views() >= kSymmetricSilhouetteIou)
      turns.push_back(k * 360.0 / grid.azimuth_bins);
  }
  return turns;
}

}  // namespace dmask
