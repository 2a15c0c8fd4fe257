#include "cache/merge.h"

#include <memory>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "cache/cache.h"
#include "util/status.h"

namespace dmask {
namespace {

// The inputs as shards of one library: each recorded, alike, every shard once.
absl::Status CheckShards(const std::vector<std::unique_ptr<CacheReader>>& readers) {
  const CacheReader& first = *readers[0];
  const CacheProvenance& expected = first.provenance();
  std::vector<const CacheReader*> by_shard(static_cast<size_t>(expected.shard_count), nullptr);
  for (const auto& reader : readers) {
    const CacheProvenance& shard = reader->provenance();
    if (!shard.recorded()) {
      return absl::FailedPreconditionError(
          absl::StrCat("cache '", reader->path(),
                       "' records no shard (it was written before dmask recorded shards); run "
                       "its precompute again (its models are reused)"));
    }
    if (!SameRenderOptions(reader->options(), first.options()) ||
        reader->render_version() != first.render_version()) {
      return absl::FailedPreconditionError(absl::StrCat("cache '", reader->path(),
                                                        "' was rendered with other options than '",
                                                        first.path(), "'"));
    }
    if (shard.shard_count != expected.shard_count) {
      return absl::FailedPreconditionError(
          absl::StrCat("cache '", reader->path(), "' is shard ", shard.shard_index, "/",
                       shard.shard_count, ", '", first.path(), "' is shard ", expected.shard_index,
                       "/", expected.shard_count, ": shards of one run share N"));
    }
    if (shard.library_hash != expected.library_hash ||
        shard.library_models != expected.library_models) {
      return absl::FailedPreconditionError(absl::StrCat(
          "cache '", reader->path(), "' is a shard of another library than '", first.path(), "' (",
          shard.library_models, " models, library hash ", shard.library_hash.ToHex(), ", against ",
          expected.library_models, ", ", expected.library_hash.ToHex(),
          "): a library that changed between the shards' runs is another library; run the "
          "shards again (their models are reused)"));
    }
    const CacheReader*& slot = by_shard[static_cast<size_t>(shard.shard_index)];
    if (slot != nullptr) {
      return absl::FailedPreconditionError(
          absl::StrCat("shard ", shard.shard_index, "/", shard.shard_count, " is given twice: '",
                       slot->path(), "' and '", reader->path(), "'"));
    }
    slot = reader.get();
  }
  std::vector<std::string> missing;
  for (size_t k = 0; k < by_shard.size(); ++k) {
    if (by_shard[k] == nullptr) missing.push_back(absl::StrCat(k));
  }
  if (!missing.empty()) {
    return absl::FailedPreconditionError(
        absl::StrCat(missing.size() == 1 ? "shard " : "shards ", absl::StrJoin(missing, ", "),
                     " of ", expected.shard_count, missing.size() == 1 ? " is" : " are",
                     " missing (", readers.size(), " of ", expected.shard_count, " given)"));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<Hash128> MergeCaches(const std::vector<std::string>& inputs,
                                    const std::string& output) {
  if (inputs.empty()) return absl::InvalidArgumentError("merge needs at least one input cache");
  std::vector<std::unique_ptr<CacheReader>> readers;
  for (const std::string& path : inputs) {
    DMASK_ASSIGN_OR_RETURN(std::unique_ptr<CacheReader> reader, CacheReader::Open(path));
    readers.push_back(std::move(reader));
  }
  DMASK_RETURN_IF_ERROR(CheckShards(readers));
  const DMaskOptions& options = readers[0]->options();
  CacheWriter writer(options);
  CacheProvenance whole = readers[0]->provenance();
  whole.shard_index = 0;
  whole.shard_count = 1;
  writer.SetProvenance(whole);
  // Shards hold disjoint models (each id hashes to one shard).
  for (const auto& reader : readers) {
    for (int64_t i = 0; i < reader->model_count(); ++i) {
      DMASK_ASSIGN_OR_RETURN(const uint8_t* grid, reader->Grid(i));
      DMASK_RETURN_IF_ERROR(
          writer.Add(reader->model(i), std::vector<uint8_t>(grid, grid + options.grid_bytes())));
    }
  }
  return writer.Write(output);
}

}  // namespace dmask
