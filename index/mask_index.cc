#include "index/mask_index.h"

#include <algorithm>
#include <cstring>

#include "absl/strings/str_cat.h"
#include "util/file.h"
#include "util/parallel.h"
#include "util/status.h"

namespace dmask {
namespace {

constexpr char kMagic[8] = {'D', 'M', 'A', 'S', 'K', 'I', 'D', 'X'};
constexpr uint32_t kFormatVersion = 2;

struct Header {
  char magic[8];
  uint32_t format_version;
  uint32_t match_size;
  uint32_t descriptor_kind;
  uint32_t descriptor_side;
  uint32_t pca_dims;
  uint32_t dims;
  uint32_t azimuth_bins;
  uint32_t elevation_bins;
  uint64_t model_count;
  uint64_t entry_count;
  uint64_t source_high;
  uint64_t source_low;
  uint64_t payload_bytes;
  uint64_t payload_checksum;
  uint64_t header_checksum;  // of the bytes before it
};
static_assert(sizeof(Header) == 96, "index header layout");

void Append(std::string* out, const void* data, size_t size) {
  out->append(static_cast<const char*>(data), size);
}

void AppendString(std::string* out, const std::string& text) {
  const uint32_t size = static_cast<uint32_t>(text.size());
  Append(out, &size, sizeof(size));
  out->append(text);
}

// Reads the payload front to back; every read is bounds checked.
class PayloadReader {
 public:
  PayloadReader(const char* data, size_t size) : data_(data), size_(size) {}

  bool Read(void* out, size_t size) {
    if (size > size_ - offset_) return false;
    std::memcpy(out, data_ + offset_, size);
    offset_ += size;
    return true;
  }
  bool ReadString(std::string* out) {
    uint32_t size = 0;
    if (!Read(&size, sizeof(size)) || size > size_ - offset_) return false;
    out->assign(data_ + offset_, size);
    offset_ += size;
    return true;
  }
  bool done() const { return offset_ == size_; }

 private:
  const char* data_;
  size_t size_;
  size_t offset_ = 0;
};

}  // namespace

struct MaskIndex::Category {
  std::vector<int64_t> entries;  // gallery entries, in search order
  std::unique_ptr<NeighbourSearch> search;
};

absl::Status MaskIndexOptions::Check() const {
  DMASK_RETURN_IF_ERROR(descriptor.Check());
  DMASK_RETURN_IF_ERROR(search.Check());
  DMASK_RETURN_IF_ERROR(matching.Check());
  if (shortlist < 1 || shortlist > 100000) {
    return absl::InvalidArgumentError(
        absl::StrCat("shortlist must be in 1..100000, got ", shortlist));
  }
  return absl::OkStatus();
}

std::string DefaultIndexPath(const std::string& cache_path) {
  return absl::StrCat(cache_path, ".index");
}

MaskIndex::MaskIndex(Gallery gallery, const MaskIndexOptions& options)
    : gallery_(std::move(gallery)), options_(options) {
  options_.matching.match_size = gallery_.match_size;
}

MaskIndex::~MaskIndex() = default;

absl::StatusOr<std::unique_ptr<MaskIndex>> MaskIndex::Create(Gallery gallery,
                                                             const MaskIndexOptions& options,
                                                             int threads) {
  DMASK_RETURN_IF_ERROR(options.Check());
  if (gallery.size() == 0) return absl::InvalidArgumentError("the gallery is empty");
  auto index = std::unique_ptr<MaskIndex>(new MaskIndex(std::move(gallery), options));
  const DescriptorOptions& descriptor = index->options_.descriptor;
  const Gallery& source = index->gallery_;
  const size_t raw_dims = static_cast<size_t>(descriptor.raw_dims());
  std::vector<float> raw(static_cast<size_t>(source.size()) * raw_dims);
  ParallelFor(source.size(), threads, [&](int64_t entry, int) {
    RawDescriptor(source.Rows(entry), source.match_size, descriptor,
                  &raw[static_cast<size_t>(entry) * raw_dims]);
  });
  if (descriptor.pca_dims > 0) {
    index->projection_ =
        Projection::Fit(raw.data(), source.size(), descriptor.raw_dims(), descriptor.pca_dims);
    const size_t dims = static_cast<size_t>(descriptor.pca_dims);
    index->descriptors_.resize(static_cast<size_t>(source.size()) * dims);
    ParallelFor(source.size(), threads, [&](int64_t entry, int) {
      index->projection_.Apply(&raw[static_cast<size_t>(entry) * raw_dims],
                               &index->descriptors_[static_cast<size_t>(entry) * dims]);
    });
  } else {
    index->descriptors_ = std::move(raw);
  }
  DMASK_RETURN_IF_ERROR(index->BuildSearch());
  return index;
}

absl::Status MaskIndex::BuildSearch() {
  std::map<std::string, std::vector<int64_t>> members;
  for (int64_t entry = 0; entry < gallery_.size(); ++entry) {
    members[gallery_.Category(entry)].push_back(entry);
    members[""].push_back(entry);
  }
  const size_t dims = static_cast<size_t>(options_.descriptor.dims());
  for (auto& [name, entries] : members) {
    auto category = std::make_unique<Category>();
    category->entries = std::move(entries);
    std::vector<float> data(category->entries.size() * dims);
    for (size_t i = 0; i < category->entries.size(); ++i) {
      std::memcpy(&data[i * dims], &descriptors_[static_cast<size_t>(category->entries[i]) * dims],
                  dims * sizeof(float));
    }
    DMASK_ASSIGN_OR_RETURN(category->search,
                           NeighbourSearch::Create(options_.search, data.data(),
                                                   static_cast<int64_t>(category->entries.size()),
                                                   static_cast<int>(dims), options_.shortlist));
    categories_[name] = std::move(category);
  }
  return absl::OkStatus();
}

absl::Status MaskIndex::Save(const std::string& path) const {
  const DescriptorOptions& descriptor = options_.descriptor;
  std::string payload;
  AppendString(&payload, gallery_.source_path);
  for (const GalleryModel& model : gallery_.models) {
    AppendString(&payload, model.id);
    AppendString(&payload, model.category);
  }
  Append(&payload, gallery_.entries.data(), gallery_.entries.size() * sizeof(GalleryEntry));
  Append(&payload, gallery_.rows.data(), gallery_.rows.size() * sizeof(uint64_t));
  if (descriptor.pca_dims > 0) {
    Append(&payload, projection_.mean.data(), projection_.mean.size() * sizeof(float));
    Append(&payload, projection_.basis.data(), projection_.basis.size() * sizeof(float));
  }
  Append(&payload, descriptors_.data(), descriptors_.size() * sizeof(float));

  Header header;
  std::memset(&header, 0, sizeof(header));
  std::memcpy(header.magic, kMagic, sizeof(kMagic));
  header.format_version = kFormatVersion;
  header.match_size = static_cast<uint32_t>(gallery_.match_size);
  header.descriptor_kind = static_cast<uint32_t>(descriptor.kind);
  header.descriptor_side = static_cast<uint32_t>(descriptor.side);
  header.pca_dims = static_cast<uint32_t>(descriptor.pca_dims);
  header.dims = static_cast<uint32_t>(descriptor.dims());
  header.azimuth_bins = static_cast<uint32_t>(gallery_.grid.azimuth_bins);
  header.elevation_bins = static_cast<uint32_t>(gallery_.grid.elevation_bins);
  header.model_count = gallery_.models.size();
  header.entry_count = gallery_.entries.size();
  header.source_high = gallery_.source.high;
  header.source_low = gallery_.source.low;
  header.payload_bytes = payload.size();
  header.payload_checksum = Checksum64(payload.data(), payload.size());
  header.header_checksum = Checksum64(&header, offsetof(Header, header_checksum));
  AtomicFileWriter writer;
  DMASK_RETURN_IF_ERROR(writer.Open(path));
  DMASK_RETURN_IF_ERROR(writer.Write(&header, sizeof(header)));
  DMASK_RETURN_IF_ERROR(writer.Write(payload));
  return writer.Commit();
}

absl::StatusOr<std::unique_ptr<MaskIndex>> MaskIndex::Load(const std::string& path,
                                                           const MaskIndexOptions& options) {
  DMASK_RETURN_IF_ERROR(options.Check());
  DMASK_ASSIGN_OR_RETURN(const std::string bytes, ReadFile(path));
  auto damaged = [&path](const std::string& what) {
    return absl::DataLossError(absl::StrCat("index '", path, "': ", what));
  };
  if (bytes.size() < sizeof(Header)) return damaged("truncated");
  Header header;
  std::memcpy(&header, bytes.data(), sizeof(header));
  if (std::memcmp(header.magic, kMagic, sizeof(kMagic)) != 0) {
    return absl::InvalidArgumentError(absl::StrCat("'", path, "' is not a dmask index"));
  }
  if (header.header_checksum != Checksum64(&header, offsetof(Header, header_checksum))) {
    return damaged("the header fails its checksum");
  }
  if (header.format_version != kFormatVersion) {
    return absl::FailedPreconditionError(absl::StrCat("index '", path, "' has format version ",
                                                      header.format_version, "; this dmask reads ",
                                                      kFormatVersion, " (rebuild it)"));
  }
  if (header.payload_bytes != bytes.size() - sizeof(Header)) return damaged("truncated");
  const char* payload = bytes.data() + sizeof(Header);
  if (Checksum64(payload, header.payload_bytes) != header.payload_checksum) {
    return damaged("the payload fails its checksum");
  }
  MaskIndexOptions loaded = options;
  loaded.descriptor.kind = static_cast<DescriptorKind>(header.descriptor_kind);
  loaded.descriptor.side = static_cast<int>(header.descriptor_side);
  loaded.descriptor.pca_dims = static_cast<int>(header.pca_dims);
  Gallery gallery;
  gallery.match_size = static_cast<int>(header.match_size);
  gallery.grid.azimuth_bins = static_cast<int>(header.azimuth_bins);
  gallery.grid.elevation_bins = static_cast<int>(header.elevation_bins);
  gallery.source = {header.source_high, header.source_low};
  TemplateMatchOptions matching;
  matching.match_size = gallery.match_size;
  if (header.descriptor_kind > 1 || !loaded.descriptor.Check().ok() ||
      header.dims != static_cast<uint32_t>(loaded.descriptor.dims()) || !matching.Check().ok() ||
      !gallery.grid.Check().ok() || header.entry_count == 0 ||
      header.model_count > header.entry_count || header.entry_count > (uint64_t{1} << 31)) {
    return damaged("its header holds impossible sizes");
  }
  PayloadReader reader(payload, header.payload_bytes);
  bool ok = reader.ReadString(&gallery.source_path);
  gallery.models.resize(header.model_count);
  for (GalleryModel& model : gallery.models) {
    ok = ok && reader.ReadString(&model.id) && reader.ReadString(&model.category);
  }
  gallery.entries.resize(header.entry_count);
  gallery.rows.resize(header.entry_count * header.match_size);
  ok = ok && reader.Read(gallery.entries.data(), gallery.entries.size() * sizeof(GalleryEntry)) &&
       reader.Read(gallery.rows.data(), gallery.rows.size() * sizeof(uint64_t));
  auto index = std::unique_ptr<MaskIndex>(new MaskIndex(std::move(gallery), loaded));
  if (loaded.descriptor.pca_dims > 0) {
    Projection& projection = index->projection_;
    projection.input_dims = loaded.descriptor.raw_dims();
    projection.output_dims = loaded.descriptor.pca_dims;
    projection.mean.resize(static_cast<size_t>(projection.input_dims));
    projection.basis.resize(static_cast<size_t>(projection.input_dims) *
                            static_cast<size_t>(projection.output_dims));
    ok = ok && reader.Read(projection.mean.data(), projection.mean.size() * sizeof(float)) &&
         reader.Read(projection.basis.data(), projection.basis.size() * sizeof(float));
  }
  index->descriptors_.resize(header.entry_count * header.dims);
  ok = ok && reader.Read(index->descriptors_.data(), index->descriptors_.size() * sizeof(float));
  if (!ok || !reader.done()) return damaged("its payload does not match its header");
  for (const GalleryEntry& entry : index->gallery_.entries) {
    if (entry.model < 0 || static_cast<uint64_t>(entry.model) >= header.model_count ||
        entry.azimuth_bin < 0 || entry.azimuth_bin >= index->gallery_.grid.azimuth_bins ||
        entry.elevation_bin < 0 || entry.elevation_bin >= index->gallery_.grid.elevation_bins) {
      return damaged("an entry names a model or bin that does not exist");
    }
  }
  DMASK_RETURN_IF_ERROR(index->BuildSearch());
  return index;
}

absl::StatusOr<std::unique_ptr<MaskIndex>> MaskIndex::LoadForCache(
    const std::string& path, const CacheReader& cache, const MaskIndexOptions& options) {
  DMASK_ASSIGN_OR_RETURN(std::unique_ptr<MaskIndex> index, Load(path, options));
  if (index->gallery_.source != cache.content_hash()) {
    return absl::FailedPreconditionError(absl::StrCat(
        "index '", path, "' was built from another cache (content ", index->gallery_.source.ToHex(),
        "); cache '", cache.path(), "' has content ", cache.content_hash().ToHex(),
        ": rebuild it with dmask index build --cache ", cache.path()));
  }
  return index;
}

std::vector<float> MaskIndex::QueryDescriptor(const TemplateMatcher::Query& query) const {
  const DescriptorOptions& descriptor = options_.descriptor;
  std::vector<float> raw(static_cast<size_t>(descriptor.raw_dims()));
  RawDescriptor(query.rows.data(), gallery_.match_size, descriptor, raw.data());
  if (descriptor.pca_dims == 0) return raw;
  std::vector<float> projected(static_cast<size_t>(descriptor.pca_dims));
  projection_.Apply(raw.data(), projected.data());
  return projected;
}

std::vector<int64_t> MaskIndex::ShortlistOf(const TemplateMatcher::Query& query,
                                            const std::string& category_name) const {
  const auto found = categories_.find(category_name);
  if (found == categories_.end()) return {};  // a category of models without entries
  const Category& category = *found->second;
  const std::vector<float> descriptor = QueryDescriptor(query);
  std::vector<int64_t> entries = category.search->Search(descriptor.data(), options_.shortlist);
  for (int64_t& entry : entries) entry = category.entries[static_cast<size_t>(entry)];
  return entries;
}

absl::StatusOr<std::vector<int64_t>> MaskIndex::Shortlist(const RetrievalRequest& request) const {
  DMASK_RETURN_IF_ERROR(CheckRetrievalRequest(gallery_, request));
  const TemplateMatcher matcher(options_.matching);
  return ShortlistOf(matcher.Prepare(request.packed_query, request.mask_size), request.category);
}

absl::StatusOr<RetrievalResult> MaskIndex::Retrieve(const RetrievalRequest& request) const {
  DMASK_RETURN_IF_ERROR(CheckRetrievalRequest(gallery_, request));
  const TemplateMatcher matcher(options_.matching);
  const TemplateMatcher::Query query = matcher.Prepare(request.packed_query, request.mask_size);
  const std::vector<int64_t> shortlist = ShortlistOf(query, request.category);
  std::vector<ScoredEntry> scored;
  scored.reserve(shortlist.size());
  for (const int64_t entry : shortlist) {
    scored.push_back({entry, matcher.Score(query, gallery_.Rows(entry))});
  }
  return RankScoredEntries(gallery_, scored, request.top_k, request.view_prior,
                           request.prior_weight);
}

int64_t MaskIndex::search_bytes() const {
  int64_t bytes = static_cast<int64_t>(descriptors_.size() * sizeof(float));
  for (const auto& [name, category] : categories_) {
    bytes += static_cast<int64_t>(category->entries.size() * sizeof(int64_t)) +
             category->search->structure_bytes() +
             static_cast<int64_t>(category->entries.size()) * options_.descriptor.dims() *
                 static_cast<int64_t>(sizeof(float));
  }
  return bytes;
}

}  // namespace dmask
