#pragma once

// ParallelFor(count, threads, body) calls body(index, worker) for every index
// in [0, count) on `threads` workers (the calling thread is one of them);
// `worker` in [0, threads) lets a body use per-worker scratch memory.
// Indices are handed out in increasing order, one at a time.

#include <cstdint>
#include <functional>
#include <string>

#include "absl/status/status.h"

namespace dmask {

int HardwareThreads();

void ParallelFor(int64_t count, int threads,
                 const std::function<void(int64_t index, int worker)>& body);

// ParallelFor of a body that may fail: after the first failure no index is
// begun and that failure is returned (the indices already running finish).
// A non-empty `progress` labels a progress bar (util/progress.h) advanced as
// each index succeeds. `threads` <= 0: HardwareThreads().
absl::Status ParallelForStatus(int64_t count, int threads, const std::string& progress,
                               const std::function<absl::Status(int64_t index, int worker)>& body);

}  // namespace dmask
