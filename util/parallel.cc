#include "util/parallel.h"

#include <algorithm>
#include <atomic>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "util/progress.h"

namespace dmask {

int HardwareThreads() { return std::max(1, static_cast<int>(std::thread::hardware_concurrency())); }

void ParallelFor(int64_t count, int threads,
                 const std::function<void(int64_t index, int worker)>& body) {
  threads = static_cast<int>(std::clamp<int64_t>(threads, 1, std::max<int64_t>(count, 1)));
  std::atomic<int64_t> next{0};
  auto run = [&](int worker) {
    for (int64_t i = next.fetch_add(1); i < count; i = next.fetch_add(1)) {
      body(i, worker);
    }
  };
  std::vector<std::thread> pool;
  pool.reserve(static_cast<size_t>(threads - 1));
  for (int worker = 1; worker < threads; ++worker) pool.emplace_back(run, worker);
  run(0);
  for (std::thread& thread : pool) thread.join();
}

absl::Status ParallelForStatus(int64_t count, int threads, const std::string& progress,
                               const std::function<absl::Status(int64_t index, int worker)>& body) {
  std::mutex mutex;
  absl::Status first_error;
  std::atomic<bool> failed{false};
  std::unique_ptr<ProgressBar> bar;
  if (!progress.empty()) bar = std::make_unique<ProgressBar>(progress, count);
  ParallelFor(count, threads > 0 ? threads : HardwareThreads(), [&](int64_t index, int worker) {
    if (failed.load()) return;
    const absl::Status status = body(index, worker);
    std::lock_guard<std::mutex> lock(mutex);
    if (!status.ok()) {
      if (!failed.exchange(true)) first_error = status;
    } else if (bar) {
      bar->Advance();
    }
  });
  return first_error;
}

}  // namespace dmask
