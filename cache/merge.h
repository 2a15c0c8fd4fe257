#pragma once

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "util/hash.h"

namespace dmask {

// Combines the shard caches of one library (precompute --shard K/N, each K
// of 0..N-1 exactly once) into `output`, byte for byte the cache a single run
// over the library writes. Refused, naming the file and what is wrong: a
// cache that records no shard (written before shard records), shards of
// another N, of another library or of a library that changed between them
// (their library hashes differ), of other render options, a shard given
// twice, a shard missing.
absl::StatusOr<Hash128> MergeCaches(const std::vector<std::string>& inputs,
                                    const std::string& output);

}  // namespace dmask
