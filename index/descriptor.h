#pragma once

// Mask descriptors for the retrieval shortlist, compared by L2 distance:
//  - area: the R×R mask area-averaged to D×D cells (each value the covered
//    fraction of its cell);
//  - distance: the signed distance to the mask's boundary (positive inside),
//    clipped to ±R/8 and scaled to ±1, area-averaged to D×D cells. Unlike the
//    area fractions it changes smoothly as a boundary moves, so a mask that
//    is ragged, eroded or dilated by a few pixels stays near its clean self.
// Either may be reduced to its first principal components (a Projection
// fitted on the gallery), which makes the index smaller and faster.

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace dmask {

enum class DescriptorKind { kArea = 0, kDistance = 1 };

absl::StatusOr<DescriptorKind> ParseDescriptorKind(const std::string& name);
std::string DescriptorKindName(DescriptorKind kind);

struct DescriptorOptions {
  DescriptorKind kind = DescriptorKind::kDistance;
  int side = 16;      // D
  int pca_dims = 32;  // principal components kept; 0 keeps all D² values

  absl::Status Check() const;
  int raw_dims() const { return side * side; }
  int dims() const { return pca_dims > 0 ? pca_dims : raw_dims(); }
};

// The D² raw values of a mask given as R rows of R bits (template_matcher.h).
void RawDescriptor(const uint64_t* rows, int match_size, const DescriptorOptions& options,
                   float* out);

// y = B·(x − mean): the first principal components of a set of vectors.
struct Projection {
  int input_dims = 0;
  int output_dims = 0;
  std::vector<float> mean;   // input_dims
  std::vector<float> basis;  // output_dims × input_dims, rows orthonormal

  // Fits on at most `max_samples` of the `count` rows of `data` (evenly
  // spaced, so the result is deterministic).
  static Projection Fit(const float* data, int64_t count, int input_dims, int output_dims,
                        int64_t max_samples = 50000);
  void Apply(const float* in, float* out) const;
};

}  // namespace dmask
