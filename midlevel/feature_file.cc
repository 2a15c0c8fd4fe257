#include "midlevel/feature_file.h"

#include <cstring>

#include "absl/strings/str_cat.h"
#include "util/hash.h"
#include "util/status.h"

namespace dmask {
namespace {

constexpr char kMagic[8] = {'D', 'M', 'F', 'E', 'A', 'T', '0', '1'};
constexpr size_t kAlignment = 64;
constexpr uint32_t kMaxHeaderBytes = 1u << 30;

// 2: the header names the crop margin.
constexpr int kVersion = 2;

size_t Padded(size_t offset) { return (offset + kAlignment - 1) / kAlignment * kAlignment; }

nlohmann::json HeaderJson(const FeatureFileHeader& header) {
  return {{"version", kVersion},           {"tasks", header.tasks},   {"encoders", header.encoders},
          {"channels", header.channels},   {"side", header.side},     {"margin", header.margin},
          {"count", header.images.size()}, {"images", header.images}, {"source", header.source},
          {"mirrored", header.mirrored}};
}

}  // namespace

absl::Status FeatureFileWriter::Open(const std::string& path, const FeatureFileHeader& header) {
  if (header.channels < 1 || header.side < 1 || header.channels > 4096 || header.side > 1024) {
    return absl::InvalidArgumentError("feature file: channels and side must be positive");
  }
  header_ = header;
  appended_ = 0;
  DMASK_RETURN_IF_ERROR(file_.Open(path));
  const std::string json = HeaderJson(header).dump();
  const auto length = static_cast<uint32_t>(json.size());
  const uint64_t checksum = Checksum64(json.data(), json.size());
  DMASK_RETURN_IF_ERROR(file_.Write(kMagic, sizeof(kMagic)));
  DMASK_RETURN_IF_ERROR(file_.Write(&length, sizeof(length)));
  DMASK_RETURN_IF_ERROR(file_.Write(json));
  DMASK_RETURN_IF_ERROR(file_.Write(&checksum, sizeof(checksum)));
  const size_t written = sizeof(kMagic) + sizeof(length) + json.size() + sizeof(checksum);
  return file_.Write(std::string(Padded(written) - written, '\0'));
}

absl::Status FeatureFileWriter::Append(const float* features) {
  if (appended_ >= header_.images.size()) {
    return absl::FailedPreconditionError("feature file: more records than images");
  }
  const size_t bytes = header_.record_floats() * sizeof(float);
  const uint64_t checksum = Checksum64(features, bytes);
  DMASK_RETURN_IF_ERROR(file_.Write(features, bytes));
  DMASK_RETURN_IF_ERROR(file_.Write(&checksum, sizeof(checksum)));
  ++appended_;
  return absl::OkStatus();
}

absl::Status FeatureFileWriter::Commit() {
  if (appended_ != header_.images.size()) {
    return absl::FailedPreconditionError(absl::StrCat("feature file: ", appended_, " of ",
                                                      header_.images.size(), " records written"));
  }
  return file_.Commit();
}

absl::StatusOr<FeatureFile> FeatureFile::Open(const std::string& path) {
  FeatureFile file;
  DMASK_ASSIGN_OR_RETURN(file.file_, MappedFile::Open(path));
  const uint8_t* data = file.file_.data();
  const size_t size = file.file_.size();
  const auto damaged = [&](const std::string& what) {
    return absl::DataLossError(absl::StrCat("feature file '", path, "': ", what));
  };
  uint32_t length = 0;
  if (size < sizeof(kMagic) + sizeof(length) || std::memcmp(data, kMagic, sizeof(kMagic)) != 0) {
    return damaged("not a dmask feature file (bad magic)");
  }
  std::memcpy(&length, data + sizeof(kMagic), sizeof(length));
  const size_t json_offset = sizeof(kMagic) + sizeof(length);
  if (length > kMaxHeaderBytes || size < json_offset + length + sizeof(uint64_t)) {
    return damaged("truncated header");
  }
  uint64_t checksum = 0;
  std::memcpy(&checksum, data + json_offset + length, sizeof(checksum));
  if (Checksum64(data + json_offset, length) != checksum)
    return damaged("header checksum mismatch");
  const nlohmann::json json = nlohmann::json::parse(data + json_offset, data + json_offset + length,
                                                    nullptr, /*allow_exceptions=*/false);
  if (json.is_discarded() || !json.is_object()) return damaged("the header is not JSON");
  if (json.value("version", 0) != kVersion) {
    return absl::FailedPreconditionError(
        absl::StrCat("feature file '", path, "' was made by another dmask (format version ",
                     json.value("version", 0), ", this one reads ", kVersion,
                     "); make it again with dmask features"));
  }
  try {
    FeatureFileHeader& header = file.header_;
    header.tasks = json.at("tasks").get<std::vector<std::string>>();
    header.encoders = json.at("encoders");
    header.channels = json.at("channels").get<int>();
    header.side = json.at("side").get<int>();
    header.margin = json.at("margin").get<double>();
    header.images = json.at("images").get<std::vector<std::string>>();
    header.source = json.at("source").get<std::string>();
    header.mirrored = json.value("mirrored", false);  // files written before it were not
    if (json.at("count").get<size_t>() != header.images.size()) {
      return damaged("count and image list disagree");
    }
  } catch (const nlohmann::json::exception& error) {
    return damaged(absl::StrCat("bad header: ", error.what()));
  }
  if (file.header_.channels < 1 || file.header_.side < 1) return damaged("bad shape in header");
  file.records_offset_ = Padded(json_offset + length + sizeof(checksum));
  const size_t record = file.header_.record_floats() * sizeof(float) + sizeof(uint64_t);
  const size_t expected = file.records_offset_ + record * file.header_.images.size();
  if (size != expected) {
    return damaged(absl::StrCat(size, " bytes, expected ", expected, " for ",
                                file.header_.images.size(), " records"));
  }
  return file;
}

absl::Status FeatureFile::Read(size_t index, float* out) const {
  if (index >= size()) {
    return absl::OutOfRangeError(
        absl::StrCat("feature record ", index, " of ", size(), " in '", file_.path(), "'"));
  }
  const size_t bytes = header_.record_floats() * sizeof(float);
  const uint8_t* record = file_.data() + records_offset_ + index * (bytes + sizeof(uint64_t));
  uint64_t checksum = 0;
  std::memcpy(&checksum, record + bytes, sizeof(checksum));
  if (Checksum64(record, bytes) != checksum) {
    return absl::DataLossError(absl::StrCat("feature file '", file_.path(), "': record ", index,
                                            " (", header_.images[index], ") is damaged"));
  }
  std::memcpy(out, record, bytes);
  return absl::OkStatus();
}

absl::Status FeatureFile::Verify() const {
  std::vector<float> scratch(header_.record_floats());
  for (size_t i = 0; i < size(); ++i) DMASK_RETURN_IF_ERROR(Read(i, scratch.data()));
  return absl::OkStatus();
}

}  // namespace dmask
