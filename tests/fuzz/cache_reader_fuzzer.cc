// libFuzzer target: open, verify and read every mask of an arbitrary file
// as a cache.

#include <sys/mman.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <string>

#include "cache/cache.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const int fd = memfd_create("dmask-cache-fuzz", 0);
  if (fd < 0) return 0;
  if (ftruncate(fd, 0) != 0 || pwrite(fd, data, size, 0) != static_cast<ssize_t>(size)) return 0;
  auto reader = dmask::CacheReader::Open("/proc/self/fd/" + std::to_string(fd));
  if (!reader.ok()) return 0;
  (void)(*reader)->Verify();
  for (int64_t model = 0; model < (*reader)->model_count(); ++model) {
    for (int view = 0; view < (*reader)->options().grid.views(); ++view) {
      (void)(*reader)->Mask(model, view);
    }
  }
  return 0;
}
