#pragma once

// ParallelFor(count, threads, body) calls body(index, worker) for every index
// in [0, count) on `threads` workers (the calling thread is one of them);
// `worker` in [0, threads) lets a body use per-worker scratch memory.
// Indices are handed out in increasing order, one at a time.

#include <cstdint>
#include <functional>

namespace dmask {

int HardwareThreads();

void ParallelFor(int64_t count, int threads,
                 const std::function<void(int64_t index, int worker)>& body);

}  // namespace dmask
