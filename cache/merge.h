#pragma once

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "util/hash.h"

namespace dmask {

// Combines caches (shards of one library, say) into `output`. All inputs must
// share render options; a model in several inputs must be identical in each.
// The result equals, byte for byte, a single run over the same models.
absl::StatusOr<Hash128> MergeCaches(const std::vector<std::string>& inputs,
                                    const std::string& output);

}  // namespace dmask
