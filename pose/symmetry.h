#pragma once

// A model's silhouette symmetries: the turns about the up axis (whole
// azimuth steps of the cache's grid) under which its D-masks stay the same.
// A pose and the pose turned by such a turn give one mask (a rectangular
// table's two ends; every turn of a round one), so no silhouette method can
// tell them apart: the mask-alone pose lets a view prior choose
// (dataset/view_prior.h), and the Pix3D benchmark reports accuracy up to them.

#include <cstdint>
#include <vector>

#include "absl/status/statusor.h"
#include "cache/cache.h"

namespace dmask {

// A turn by k azimuth steps is a symmetry when the IoU between each view and
// the view k steps on, averaged over all the grid's views, is at least this.
constexpr double kSymmetricSilhouetteIou = 0.95;

// The model's symmetries in degrees (k · 360 / azimuth bins, k ≥ 1),
// ascending; empty when it has none. Fails when a D-mask cannot be read.
absl::StatusOr<std::vector<double>> SilhouetteSymmetries(const CacheReader& cache, int64_t model);

}  // namespace dmask
