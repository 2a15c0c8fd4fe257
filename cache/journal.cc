#include "cache/journal.h"

#include <unistd.h>

#include <cstring>

#include "absl/strings/str_cat.h"
#include "util/file.h"

namespace dmask {
namespace {

constexpr uint32_t kJournalMagic = 0x524a4d44;  // "DMJR"
constexpr uint32_t kMaxRecordBytes = 64u << 20;

uint64_t OptionsFingerprint(const DMaskOptions& options) {
  Hasher128 hasher;
  HashRenderOptions(options, kRenderVersion, &hasher);
  return hasher.Finish().low;
}

void PutString(const std::string& text, std::string* out) {
  const auto size = static_cast<uint32_t>(text.size());
  out->append(reinterpret_cast<const char*>(&size), sizeof(size));
  out->append(text);
}

template <typename T>
void PutPod(const T& value, std::string* out) {
  out->append(reinterpret_cast<const char*>(&value), sizeof(value));
}

class Cursor {
 public:
  Cursor(const char* data, size_t size) : data_(data), size_(size) {}
  template <typename T>
  bool Pod(T* value) {
    if (size_ - offset_ < sizeof(T)) return false;
    std::memcpy(value, data_ + offset_, sizeof(T));
    offset_ += sizeof(T);
    return true;
  }
  bool String(std::string* text) {
    uint32_t size = 0;
    if (!Pod(&size) || size_ - offset_ < size) return false;
    text->assign(data_ + offset_, size);
    offset_ += size;
    return true;
  }
  bool Bytes(size_t count, std::vector<uint8_t>* bytes) {
    if (size_ - offset_ < count) return false;
    bytes->assign(data_ + offset_, data_ + offset_ + count);
    offset_ += count;
    return true;
  }
  bool AtEnd() const { return offset_ == size_; }

 private:
  const char* data_;
  size_t size_;
  size_t offset_ = 0;
};

}  // namespace

std::vector<JournalEntry> ReadJournal(const std::string& path, const DMaskOptions& options) {
  std::vector<JournalEntry> entries;
  auto contents = ReadFile(path);
  if (!contents.ok()) return entries;
  const uint64_t fingerprint = OptionsFingerprint(options);
  size_t offset = 0;
  while (contents->size() - offset >= 16) {
    uint32_t magic = 0, size = 0;
    std::memcpy(&magic, contents->data() + offset, 4);
    std::memcpy(&size, contents->data() + offset + 4, 4);
    if (magic != kJournalMagic || size > kMaxRecordBytes ||
        contents->size() - offset - 8 < size + uint64_t{8}) {
      break;
    }
    const char* payload = contents->data() + offset + 8;
    uint64_t checksum = 0;
    std::memcpy(&checksum, payload + size, 8);
    offset += 16 + size;
    if (checksum != Checksum64(payload, size)) break;
    Cursor cursor(payload, size);
    uint64_t record_fingerprint = 0;
    JournalEntry entry;
    MeshStats& stats = entry.model.stats;
    const bool parsed =
        cursor.Pod(&record_fingerprint) && record_fingerprint == fingerprint &&
        cursor.String(&entry.model.id) && cursor.String(&entry.model.category) &&
        cursor.String(&entry.model.name) && cursor.String(&entry.model.source_path) &&
        cursor.Pod(&entry.model.source_hash) && cursor.Pod(&stats.input_faces) &&
        cursor.Pod(&stats.dropped_points_lines) && cursor.Pod(&stats.dropped_degenerate) &&
        cursor.Pod(&stats.dropped_nonfinite) && cursor.Pod(&stats.triangles) &&
        cursor.Pod(&entry.model.normalization.center[0]) &&
        cursor.Pod(&entry.model.normalization.center[1]) &&
        cursor.Pod(&entry.model.normalization.center[2]) &&
        cursor.Pod(&entry.model.normalization.scale) &&
        cursor.Bytes(options.grid_bytes(), &entry.grid) && cursor.AtEnd();
    if (parsed) entries.push_back(std::move(entry));
  }
  return entries;
}

JournalWriter::~JournalWriter() {
  if (file_ != nullptr) std::fclose(file_);
}

absl::Status JournalWriter::Open(const std::string& path, const DMaskOptions& options) {
  path_ = path;
  options_ = options;
  file_ = std::fopen(path.c_str(), "ab");
  if (file_ == nullptr) {
    return absl::InternalError(absl::StrCat("cannot open journal '", path, "' for appending"));
  }
  return absl::OkStatus();
}

absl::Status JournalWriter::Append(const CachedModel& model, const std::vector<uint8_t>& grid) {
  std::string payload;
  payload.reserve(grid.size() + 512);
  PutPod(OptionsFingerprint(options_), &payload);
  PutString(model.id, &payload);
  PutString(model.category, &payload);
  PutString(model.name, &payload);
  PutString(model.source_path, &payload);
  PutPod(model.source_hash, &payload);
  PutPod(model.stats.input_faces, &payload);
  PutPod(model.stats.dropped_points_lines, &payload);
  PutPod(model.stats.dropped_degenerate, &payload);
  PutPod(model.stats.dropped_nonfinite, &payload);
  PutPod(model.stats.triangles, &payload);
  for (int axis = 0; axis < 3; ++axis) PutPod(model.normalization.center[axis], &payload);
  PutPod(model.normalization.scale, &payload);
  payload.append(reinterpret_cast<const char*>(grid.data()), grid.size());
  std::string record;
  PutPod(kJournalMagic, &record);
  PutPod(static_cast<uint32_t>(payload.size()), &record);
  record += payload;
  PutPod(Checksum64(payload.data(), payload.size()), &record);
  std::lock_guard<std::mutex> lock(mutex_);
  // A killed process keeps what reached the kernel, so no fsync per record.
  if (std::fwrite(record.data(), 1, record.size(), file_) != record.size() ||
      std::fflush(file_) != 0) {
    return absl::InternalError(absl::StrCat("cannot append to journal '", path_, "'"));
  }
  return absl::OkStatus();
}

void JournalWriter::Remove() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (file_ != nullptr) std::fclose(file_);
  file_ = nullptr;
  ::unlink(path_.c_str());
}

}  // namespace dmask
