#include "cache/merge.h"

#include <cstring>
#include <memory>
#include <unordered_map>

#include "absl/strings/str_cat.h"
#include "cache/cache.h"
#include "util/status.h"

namespace dmask {

absl::StatusOr<Hash128> MergeCaches(const std::vector<std::string>& inputs,
                                    const std::string& output) {
  if (inputs.empty()) return absl::InvalidArgumentError("merge needs at least one input cache");
  std::vector<std::unique_ptr<CacheReader>> readers;
  for (const std::string& path : inputs) {
    DMASK_ASSIGN_OR_RETURN(std::unique_ptr<CacheReader> reader, CacheReader::Open(path));
    if (!readers.empty() && (!SameRenderOptions(reader->options(), readers[0]->options()) ||
                             reader->render_version() != readers[0]->render_version())) {
      return absl::FailedPreconditionError(absl::StrCat(
          "cache '", path, "' was rendered with other options than '", readers[0]->path(), "'"));
    }
    readers.push_back(std::move(reader));
  }
  const DMaskOptions& options = readers[0]->options();
  CacheWriter writer(options);
  std::unordered_map<std::string, std::pair<const CacheReader*, int64_t>> seen;
  for (const auto& reader : readers) {
    for (int64_t i = 0; i < reader->model_count(); ++i) {
      const CachedModel& model = reader->model(i);
      DMASK_ASSIGN_OR_RETURN(const uint8_t* grid, reader->Grid(i));
      auto [it, inserted] = seen.emplace(model.id, std::make_pair(reader.get(), i));
      if (!inserted) {
        const CacheReader& first = *it->second.first;
        const CachedModel& other = first.model(it->second.second);
        DMASK_ASSIGN_OR_RETURN(const uint8_t* other_grid, first.Grid(it->second.second));
        if (other.source_hash != model.source_hash || other.category != model.category ||
            std::memcmp(grid, other_grid, options.grid_bytes()) != 0) {
          return absl::FailedPreconditionError(absl::StrCat("model '", model.id,
                                                            "' differs between '", first.path(),
                                                            "' and '", reader->path(), "'"));
        }
        continue;
      }
      DMASK_RETURN_IF_ERROR(
          writer.Add(model, std::vector<uint8_t>(grid, grid + options.grid_bytes())));
    }
  }
  return writer.Write(output);
}

}  // namespace dmask
