#include "cache/cache.h"

#include <algorithm>
#include <cstring>
#include <functional>
#include <numeric>

#include "absl/strings/str_cat.h"
#include "util/check.h"
#include "util/status.h"
#include "util/strings.h"

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "the cache format is little-endian");

namespace dmask {
namespace {

// See docs/cache-format.md.
constexpr char kMagic[8] = {'D', 'M', 'A', 'S', 'K', 'C', 'A', 'C'};
constexpr uint32_t kFormatVersion = 1;
constexpr uint64_t kHeaderBytes = 256;
constexpr uint64_t kRecordBytes = 192;
constexpr uint64_t kMaskAlignment = 4096;
constexpr uint64_t kMaxModels = uint64_t{1} << 24;
constexpr uint32_t kMaxStringBytes = 1 << 16;

struct Header {
  char magic[8];
  uint32_t format_version;
  uint32_t header_bytes;
  uint32_t azimuth_bins;
  uint32_t elevation_bins;
  uint32_t mask_size;
  uint32_t supersampling;
  double distance;
  uint32_t render_version;
  uint32_t record_bytes;
  uint64_t model_count;
  uint64_t table_offset;
  uint64_t strings_offset;
  uint64_t strings_bytes;
  uint64_t checksums_offset;
  uint64_t masks_offset;
  uint64_t mask_bytes;
  uint64_t file_bytes;
  uint64_t strings_checksum;
  uint64_t content_hash_high;
  uint64_t content_hash_low;
  uint32_t shard_index;  // CacheProvenance; zero in caches before 2026-12-22
  uint32_t shard_count;
  uint64_t library_models;
  uint64_t library_hash_high;
  uint64_t library_hash_low;
  uint8_t reserved[248 - 168];
  uint64_t header_checksum;  // XXH3-64 of the 248 bytes before it
};
static_assert(sizeof(Header) == kHeaderBytes, "header layout");
static_assert(offsetof(Header, shard_index) == 136, "header layout");
static_assert(offsetof(Header, reserved) == 168, "header layout");

struct StringRef {
  uint64_t offset;
  uint32_t length;
  uint32_t reserved;
};

struct Record {
  StringRef id;
  StringRef category;
  StringRef name;
  StringRef source_path;
  uint64_t source_hash_high;
  uint64_t source_hash_low;
  int64_t triangles;
  int64_t input_faces;
  int64_t dropped_points_lines;
  int64_t dropped_degenerate;
  int64_t dropped_nonfinite;
  double center[3];
  double scale;
  uint8_t reserved[184 - 152];
  uint64_t record_checksum;  // XXH3-64 of the 184 bytes before it
};
static_assert(sizeof(Record) == kRecordBytes, "record layout");

uint64_t AlignUp(uint64_t value, uint64_t alignment) {
  return (value + alignment - 1) / alignment * alignment;
}

uint64_t MaskChecksum(int64_t model, int view, const uint8_t* mask, size_t bytes) {
  Hasher128 hasher;
  hasher.UpdatePod(model);
  hasher.UpdatePod(view);
  hasher.Update(mask, bytes);
  return hasher.Finish().low;
}

Hash128 ContentHash(const DMaskOptions& options, uint32_t render_version, size_t count,
                    const std::function<const CachedModel&(size_t)>& model,
                    const std::function<const uint8_t*(size_t)>& grid) {
  Hasher128 hasher;
  hasher.UpdateField("dmask-cache-content-v1");
  HashRenderOptions(options, render_version, &hasher);
  hasher.UpdatePod(static_cast<uint64_t>(count));
  for (size_t i = 0; i < count; ++i) {
    hasher.UpdateField(model(i).id);
    hasher.UpdateField(model(i).category);
    hasher.UpdateField(model(i).name);
    hasher.Update(grid(i), options.grid_bytes());
  }
  return hasher.Finish();
}

}  // namespace

void HashRenderOptions(const DMaskOptions& options, uint32_t render_version, Hasher128* hasher) {
  hasher->UpdatePod(options.grid.azimuth_bins);
  hasher->UpdatePod(options.grid.elevation_bins);
  hasher->UpdatePod(options.mask_size);
  hasher->UpdatePod(options.supersampling);
  hasher->UpdatePod(options.distance);
  hasher->UpdatePod(render_version);
}

bool SameRenderOptions(const DMaskOptions& a, const DMaskOptions& b) {
  return a.grid.azimuth_bins == b.grid.azimuth_bins &&
         a.grid.elevation_bins == b.grid.elevation_bins && a.mask_size == b.mask_size &&
         a.supersampling == b.supersampling && a.distance == b.distance;
}

// ---- Writer ----------------------------------------------------------------

absl::Status CacheWriter::Add(CachedModel model, std::vector<uint8_t> grid) {
  if (grid.size() != options_.grid_bytes()) {
    return absl::InvalidArgumentError(absl::StrCat("model '", model.id, "' has ", grid.size(),
                                                   " mask bytes, expected ",
                                                   options_.grid_bytes()));
  }
  for (const std::string* text : {&model.id, &model.category, &model.name, &model.source_path}) {
    if (text->size() >= kMaxStringBytes || !IsValidUtf8(*text)) {
      return absl::InvalidArgumentError(
          absl::StrCat("model '", model.id, "': a field is not UTF-8 or over 64 KiB"));
    }
  }
  if (model.id.empty()) return absl::InvalidArgumentError("model id is empty");
  if (ids_.count(model.id) > 0) {
    return absl::AlreadyExistsError(absl::StrCat("duplicate model id '", model.id, "'"));
  }
  ids_[model.id] = entries_.size();
  entries_.push_back({std::move(model), std::move(grid)});
  return absl::OkStatus();
}

absl::StatusOr<Hash128> CacheWriter::Write(const std::string& path) const {
  DMASK_RETURN_IF_ERROR(options_.Check());
  std::vector<size_t> order(entries_.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::sort(order.begin(), order.end(),
            [this](size_t a, size_t b) { return entries_[a].model.id < entries_[b].model.id; });
  const size_t count = order.size();
  const int views = options_.grid.views();
  const size_t mask_bytes = options_.mask_bytes();

  std::string strings;
  auto intern = [&strings](const std::string& text) {
    StringRef ref{strings.size(), static_cast<uint32_t>(text.size()), 0};
    strings += text;
    return ref;
  };
  std::vector<Record> records(count);
  for (size_t i = 0; i < count; ++i) {
    const CachedModel& model = entries_[order[i]].model;
    Record& record = records[i];
    std::memset(&record, 0, sizeof(record));
    record.id = intern(model.id);
    record.category = intern(model.category);
    record.name = intern(model.name);
    record.source_path = intern(model.source_path);
    record.source_hash_high = model.source_hash.high;
    record.source_hash_low = model.source_hash.low;
    record.triangles = model.stats.triangles;
    record.input_faces = model.stats.input_faces;
    record.dropped_points_lines = model.stats.dropped_points_lines;
    record.dropped_degenerate = model.stats.dropped_degenerate;
    record.dropped_nonfinite = model.stats.dropped_nonfinite;
    for (int axis = 0; axis < 3; ++axis) record.center[axis] = model.normalization.center[axis];
    record.scale = model.normalization.scale;
    record.record_checksum = Checksum64(&record, offsetof(Record, record_checksum));
  }

  std::vector<uint64_t> checksums(count * static_cast<size_t>(views));
  for (size_t i = 0; i < count; ++i) {
    const uint8_t* grid = entries_[order[i]].grid.data();
    for (int view = 0; view < views; ++view) {
      checksums[i * static_cast<size_t>(views) + static_cast<size_t>(view)] = MaskChecksum(
          static_cast<int64_t>(i), view, grid + mask_bytes * static_cast<size_t>(view), mask_bytes);
    }
  }
  const Hash128 content = ContentHash(
      options_, kRenderVersion, count,
      [&](size_t i) -> const CachedModel& { return entries_[order[i]].model; },
      [&](size_t i) { return entries_[order[i]].grid.data(); });

  Header header;
  std::memset(&header, 0, sizeof(header));
  std::memcpy(header.magic, kMagic, sizeof(kMagic));
  header.format_version = kFormatVersion;
  header.header_bytes = kHeaderBytes;
  header.azimuth_bins = static_cast<uint32_t>(options_.grid.azimuth_bins);
  header.elevation_bins = static_cast<uint32_t>(options_.grid.elevation_bins);
  header.mask_size = static_cast<uint32_t>(options_.mask_size);
  header.supersampling = static_cast<uint32_t>(options_.supersampling);
  header.distance = options_.distance;
  header.render_version = kRenderVersion;
  header.record_bytes = kRecordBytes;
  header.model_count = count;
  header.table_offset = kHeaderBytes;
  header.strings_offset = header.table_offset + kRecordBytes * count;
  header.strings_bytes = strings.size();
  header.checksums_offset = AlignUp(header.strings_offset + strings.size(), 8);
  header.masks_offset =
      AlignUp(header.checksums_offset + checksums.size() * sizeof(uint64_t), kMaskAlignment);
  header.mask_bytes = mask_bytes;
  header.file_bytes = header.masks_offset + options_.grid_bytes() * count;
  header.strings_checksum = Checksum64(strings.data(), strings.size());
  header.content_hash_high = content.high;
  header.content_hash_low = content.low;
  header.shard_index = static_cast<uint32_t>(provenance_.shard_index);
  header.shard_count = static_cast<uint32_t>(provenance_.shard_count);
  header.library_models = static_cast<uint64_t>(provenance_.library_models);
  header.library_hash_high = provenance_.library_hash.high;
  header.library_hash_low = provenance_.library_hash.low;
  header.header_checksum = Checksum64(&header, offsetof(Header, header_checksum));

  AtomicFileWriter writer;
  DMASK_RETURN_IF_ERROR(writer.Open(path));
  DMASK_RETURN_IF_ERROR(writer.Write(&header, sizeof(header)));
  DMASK_RETURN_IF_ERROR(writer.Write(records.data(), records.size() * sizeof(Record)));
  DMASK_RETURN_IF_ERROR(writer.Write(strings));
  const std::string zeros(kMaskAlignment, '\0');
  DMASK_RETURN_IF_ERROR(
      writer.Write(zeros.data(), header.checksums_offset - writer.bytes_written()));
  DMASK_RETURN_IF_ERROR(writer.Write(checksums.data(), checksums.size() * sizeof(uint64_t)));
  DMASK_RETURN_IF_ERROR(writer.Write(zeros.data(), header.masks_offset - writer.bytes_written()));
  for (size_t i = 0; i < count; ++i) {
    DMASK_RETURN_IF_ERROR(writer.Write(entries_[order[i]].grid.data(), options_.grid_bytes()));
  }
  DMASK_RETURN_IF_ERROR(writer.Commit());
  return content;
}

// ---- Reader ----------------------------------------------------------------

absl::StatusOr<std::unique_ptr<CacheReader>> CacheReader::Open(const std::string& path) {
  auto reader = std::unique_ptr<CacheReader>(new CacheReader());
  DMASK_ASSIGN_OR_RETURN(reader->file_, MappedFile::Open(path));
  DMASK_RETURN_IF_ERROR(reader->Parse());
  return reader;
}

absl::Status CacheReader::Parse() {
  const std::string& name = file_.path();
  auto damaged = [&name](const std::string& what) {
    return absl::DataLossError(absl::StrCat("cache '", name, "': ", what));
  };
  if (file_.size() < kHeaderBytes) {
    return damaged(absl::StrCat("truncated: ", file_.size(), " bytes, shorter than the header"));
  }
  Header header;
  std::memcpy(&header, file_.data(), sizeof(header));
  if (std::memcmp(header.magic, kMagic, sizeof(kMagic)) != 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("'", name, "' is not a dmask cache (bad magic)"));
  }
  if (header.header_checksum != Checksum64(&header, offsetof(Header, header_checksum))) {
    return damaged("the header fails its checksum");
  }
  if (header.format_version != kFormatVersion) {
    return absl::FailedPreconditionError(absl::StrCat("cache '", name, "' has format version ",
                                                      header.format_version, "; this dmask reads ",
                                                      kFormatVersion));
  }
  options_.grid.azimuth_bins = static_cast<int>(header.azimuth_bins);
  options_.grid.elevation_bins = static_cast<int>(header.elevation_bins);
  options_.mask_size = static_cast<int>(header.mask_size);
  options_.supersampling = static_cast<int>(header.supersampling);
  options_.distance = header.distance;
  render_version_ = header.render_version;
  content_hash_ = Hash128{header.content_hash_high, header.content_hash_low};
  provenance_.shard_index = static_cast<int>(header.shard_index);
  provenance_.shard_count = static_cast<int>(header.shard_count);
  provenance_.library_models = static_cast<int64_t>(header.library_models);
  provenance_.library_hash = Hash128{header.library_hash_high, header.library_hash_low};
  if (!options_.Check().ok() || header.record_bytes != kRecordBytes ||
      header.header_bytes != kHeaderBytes || header.model_count > kMaxModels ||
      header.shard_count > static_cast<uint32_t>(kMaxShards) ||
      (header.shard_count > 0 && header.shard_index >= header.shard_count) ||
      header.library_models > kMaxModels || header.mask_bytes != options_.mask_bytes()) {
    return damaged("the header holds impossible values");
  }
  const uint64_t count = header.model_count;
  const uint64_t views = static_cast<uint64_t>(options_.grid.views());
  const uint64_t strings_end = header.strings_offset + header.strings_bytes;
  const bool layout_ok =
      header.table_offset == kHeaderBytes &&
      header.strings_offset == header.table_offset + kRecordBytes * count &&
      header.strings_bytes < (uint64_t{1} << 40) &&
      header.checksums_offset == AlignUp(strings_end, 8) &&
      header.masks_offset == AlignUp(header.checksums_offset + count * views * 8, kMaskAlignment) &&
      header.file_bytes == header.masks_offset + options_.grid_bytes() * count;
  if (!layout_ok) return damaged("the header's section offsets are inconsistent");
  if (file_.size() != header.file_bytes) {
    return damaged(absl::StrCat(file_.size() < header.file_bytes ? "truncated" : "too long", ": ",
                                file_.size(), " bytes, the header says ", header.file_bytes));
  }
  const uint8_t* strings = file_.data() + header.strings_offset;
  if (Checksum64(strings, header.strings_bytes) != header.strings_checksum) {
    return damaged("the string table fails its checksum");
  }
  // Padding is zero, so that no byte of the file goes unchecked.
  auto zero = [this](uint64_t begin, uint64_t end) {
    for (uint64_t i = begin; i < end; ++i) {
      if (file_.data()[i] != 0) return false;
    }
    return true;
  };
  if (!zero(strings_end, header.checksums_offset) ||
      !zero(header.checksums_offset + count * views * 8, header.masks_offset)) {
    return damaged("padding between sections is not zero");
  }
  masks_offset_ = header.masks_offset;
  checksums_offset_ = header.checksums_offset;
  models_.resize(count);
  by_id_.reserve(count);
  for (uint64_t i = 0; i < count; ++i) {
    Record record;
    std::memcpy(&record, file_.data() + header.table_offset + i * kRecordBytes, sizeof(record));
    if (record.record_checksum != Checksum64(&record, offsetof(Record, record_checksum))) {
      return damaged(absl::StrCat("model record ", i, " fails its checksum"));
    }
    auto text = [&](const StringRef& ref, std::string* out) {
      if (ref.offset > header.strings_bytes || ref.length > header.strings_bytes - ref.offset) {
        return false;
      }
      out->assign(reinterpret_cast<const char*>(strings + ref.offset), ref.length);
      return true;
    };
    CachedModel& model = models_[i];
    if (!text(record.id, &model.id) || !text(record.category, &model.category) ||
        !text(record.name, &model.name) || !text(record.source_path, &model.source_path)) {
      return damaged(absl::StrCat("model record ", i, " points outside the string table"));
    }
    model.source_hash = Hash128{record.source_hash_high, record.source_hash_low};
    model.stats.triangles = record.triangles;
    model.stats.input_faces = record.input_faces;
    model.stats.dropped_points_lines = record.dropped_points_lines;
    model.stats.dropped_degenerate = record.dropped_degenerate;
    model.stats.dropped_nonfinite = record.dropped_nonfinite;
    model.normalization.center =
        Eigen::Vector3d(record.center[0], record.center[1], record.center[2]);
    model.normalization.scale = record.scale;
    if (!by_id_.emplace(model.id, static_cast<int64_t>(i)).second) {
      return damaged(absl::StrCat("model record ", i, " repeats the id '", model.id, "'"));
    }
  }
  return absl::OkStatus();
}

std::optional<int64_t> CacheReader::Find(const std::string& id) const {
  auto it = by_id_.find(id);
  if (it == by_id_.end()) return std::nullopt;
  return it->second;
}

const uint8_t* CacheReader::MaskData(int64_t model, int view) const {
  return file_.data() + masks_offset_ + options_.grid_bytes() * static_cast<uint64_t>(model) +
         options_.mask_bytes() * static_cast<uint64_t>(view);
}

absl::Status CacheReader::CheckMask(int64_t model, int view) const {
  uint64_t stored = 0;
  std::memcpy(&stored,
              file_.data() + checksums_offset_ +
                  8 * (static_cast<uint64_t>(model) * static_cast<uint64_t>(options_.grid.views()) +
                       static_cast<uint64_t>(view)),
              sizeof(stored));
  if (stored != MaskChecksum(model, view, MaskData(model, view), options_.mask_bytes())) {
    return absl::DataLossError(absl::StrCat("cache '", path(), "': mask of model ", model, " ('",
                                            models_[static_cast<size_t>(model)].id, "') view ",
                                            view, " fails its checksum"));
  }
  return absl::OkStatus();
}

absl::StatusOr<const uint8_t*> CacheReader::Mask(int64_t model, int view) const {
  if (model < 0 || model >= model_count()) {
    return absl::OutOfRangeError(
        absl::StrCat("model index ", model, " is outside 0..", model_count() - 1));
  }
  if (view < 0 || view >= options_.grid.views()) {
    return absl::OutOfRangeError(
        absl::StrCat("view ", view, " is outside 0..", options_.grid.views() - 1));
  }
  DMASK_RETURN_IF_ERROR(CheckMask(model, view));
  return MaskData(model, view);
}

absl::StatusOr<const uint8_t*> CacheReader::Grid(int64_t model) const {
  for (int view = 0; view < options_.grid.views(); ++view) {
    DMASK_RETURN_IF_ERROR(Mask(model, view).status());
  }
  return MaskData(model, 0);
}

const uint8_t* CacheReader::UncheckedGrid(int64_t model) const {
  DMASK_CHECK(model >= 0 && model < model_count());
  return MaskData(model, 0);
}

absl::Status CacheReader::Verify(std::vector<std::string>* problems) const {
  absl::Status first;
  auto note = [&](const absl::Status& status) {
    if (status.ok()) return;
    if (first.ok()) first = status;
    if (problems != nullptr) problems->emplace_back(status.message());
  };
  for (int64_t model = 0; model < model_count(); ++model) {
    for (int view = 0; view < options_.grid.views(); ++view) note(CheckMask(model, view));
  }
  if (render_version_ != kRenderVersion) {
    note(absl::FailedPreconditionError(
        absl::StrCat("cache '", path(), "' was rendered by renderer version ", render_version_,
                     "; this dmask renders version ", kRenderVersion, " (run precompute again)")));
  }
  const Hash128 content = ContentHash(
      options_, render_version_, models_.size(),
      [&](size_t i) -> const CachedModel& { return models_[i]; },
      [&](size_t i) { return MaskData(static_cast<int64_t>(i), 0); });
  if (content != content_hash_) {
    note(absl::DataLossError(
        absl::StrCat("cache '", path(), "': content hash does not match the header")));
  }
  return first;
}

}  // namespace dmask
