#pragma once

// Small helpers the benchmarks share.

#include <algorithm>
#include <vector>

namespace dmask {

// The p-quantile (0 ≤ p ≤ 1) of `values` by the nearest-rank rule; 0 when empty.
inline double Percentile(std::vector<double> values, double p) {
  if (values.empty()) return 0;
  std::sort(values.begin(), values.end());
  return values[std::min(values.size() - 1, static_cast<size_t>(p * values.size()))];
}

}  // namespace dmask
