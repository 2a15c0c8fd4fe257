#include "index/mask_index.h"

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <flann/flann.hpp>
#include <mutex>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "renderer/mask.h"
#include "util/file.h"
#include "util/parallel.h"
#include "util/status.h"

namespace dmask {
namespace {

constexpr char kMagic[8] = {'D', 'M', 'A', 'S', 'K', 'I', 'D', 'X'};
constexpr uint32_t kFormatVersion = 1;
constexpr unsigned kTreeSeed = 20261213;

struct Header {
  char magic[8];
  uint32_t format_version;
  uint32_t descriptor_side;
  uint32_t dims;
  uint32_t views;
  uint64_t count;
  uint64_t cache_content_high;
  uint64_t cache_content_low;
  uint64_t payload_checksum;
  uint64_t header_checksum;  // of the bytes before it
};
static_assert(sizeof(Header) == 64, "index header layout");

}  // namespace

struct MaskIndex::Forest {
  std::vector<int64_t> entries;  // gallery entries, in forest order
  std::vector<float> data;       // their descriptors, contiguous
  std::unique_ptr<flann::Index<flann::L2<float>>> index;
};

MaskIndex::MaskIndex(const CacheReader& cache, const MaskIndexOptions& options)
    : cache_(cache), options_(options) {}

MaskIndex::~MaskIndex() = default;

absl::Status MaskIndexOptions::Check() const {
  DMASK_RETURN_IF_ERROR(matching.Check());
  if (descriptor_side < 2 || descriptor_side > 64) {
    return absl::InvalidArgumentError(
        absl::StrCat("descriptor side must be in 2..64, got ", descriptor_side));
  }
  if (trees < 1 || trees > 64 || checks < 1 || shortlist < 1 || shortlist > 100000) {
    return absl::InvalidArgumentError("index trees, checks and shortlist must be positive");
  }
  return absl::OkStatus();
}

std::vector<float> MaskDescriptor(const uint8_t* packed, int mask_size, int side) {
  cv::Mat1f full;
  UnpackMask(packed, mask_size).convertTo(full, CV_32F, 1.0 / 255);
  cv::Mat1f cells;
  cv::resize(full, cells, cv::Size(side, side), 0, 0, cv::INTER_AREA);
  return std::vector<float>(cells.begin(), cells.end());
}

std::string DefaultIndexPath(const std::string& cache_path) {
  return absl::StrCat(cache_path, ".index");
}

absl::Status MaskIndex::Build(const CacheReader& cache, const std::string& path,
                              const MaskIndexOptions& options, int threads) {
  DMASK_RETURN_IF_ERROR(options.Check());
  const int views = cache.options().grid.views();
  const int side = options.descriptor_side;
  const size_t dims = static_cast<size_t>(side) * static_cast<size_t>(side);
  const size_t count = static_cast<size_t>(cache.model_count()) * static_cast<size_t>(views);
  std::vector<float> descriptors(count * dims);
  std::mutex failure_mutex;
  absl::Status failure;
  ParallelFor(cache.model_count(), threads, [&](int64_t model, int) {
    auto grid = cache.Grid(model);
    if (!grid.ok()) {
      std::lock_guard<std::mutex> lock(failure_mutex);
      failure = grid.status();
      return;
    }
    for (int view = 0; view < views; ++view) {
      const std::vector<float> descriptor =
          MaskDescriptor(*grid + cache.options().mask_bytes() * static_cast<size_t>(view),
                         cache.options().mask_size, side);
      std::copy(descriptor.begin(), descriptor.end(),
                descriptors.begin() + static_cast<std::ptrdiff_t>(
                                          (static_cast<size_t>(model) * views + view) * dims));
    }
  });
  DMASK_RETURN_IF_ERROR(failure);
  Header header;
  std::memset(&header, 0, sizeof(header));
  std::memcpy(header.magic, kMagic, sizeof(kMagic));
  header.format_version = kFormatVersion;
  header.descriptor_side = static_cast<uint32_t>(side);
  header.dims = static_cast<uint32_t>(dims);
  header.views = static_cast<uint32_t>(views);
  header.count = count;
  header.cache_content_high = cache.content_hash().high;
  header.cache_content_low = cache.content_hash().low;
  header.payload_checksum = Checksum64(descriptors.data(), descriptors.size() * sizeof(float));
  header.header_checksum = Checksum64(&header, offsetof(Header, header_checksum));
  AtomicFileWriter writer;
  DMASK_RETURN_IF_ERROR(writer.Open(path));
  DMASK_RETURN_IF_ERROR(writer.Write(&header, sizeof(header)));
  DMASK_RETURN_IF_ERROR(writer.Write(descriptors.data(), descriptors.size() * sizeof(float)));
  return writer.Commit();
}

absl::StatusOr<std::unique_ptr<MaskIndex>> MaskIndex::Load(const std::string& path,
                                                           const CacheReader& cache,
                                                           const MaskIndexOptions& options) {
  DMASK_RETURN_IF_ERROR(options.Check());
  DMASK_ASSIGN_OR_RETURN(std::string bytes, ReadFile(path));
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
  const Hash128 built_from{header.cache_content_high, header.cache_content_low};
  if (built_from != cache.content_hash()) {
    return absl::FailedPreconditionError(absl::StrCat(
        "index '", path, "' was built from another cache (content ", built_from.ToHex(),
        "); cache '", cache.path(), "' has content ", cache.content_hash().ToHex(),
        ": rebuild it with dmask index build --cache ", cache.path()));
  }
  const uint64_t views = static_cast<uint64_t>(cache.options().grid.views());
  if (header.views != views || header.count != static_cast<uint64_t>(cache.model_count()) * views ||
      header.dims != header.descriptor_side * header.descriptor_side ||
      bytes.size() != sizeof(Header) + header.count * header.dims * sizeof(float)) {
    return damaged("its sizes do not match its cache");
  }
  const char* payload = bytes.data() + sizeof(Header);
  if (Checksum64(payload, bytes.size() - sizeof(Header)) != header.payload_checksum) {
    return damaged("the descriptors fail their checksum");
  }
  auto index = std::unique_ptr<MaskIndex>(new MaskIndex(cache, options));
  index->options_.descriptor_side = static_cast<int>(header.descriptor_side);
  index->count_ = static_cast<int64_t>(header.count);
  index->dims_ = static_cast<int>(header.dims);
  index->descriptors_.resize(header.count * header.dims);
  std::memcpy(index->descriptors_.data(), payload, index->descriptors_.size() * sizeof(float));

  std::map<std::string, std::vector<int64_t>> members;
  for (int64_t entry = 0; entry < index->count_; ++entry) {
    const std::string& category = cache.model(entry / static_cast<int64_t>(views)).category;
    members[category].push_back(entry);
    members[""].push_back(entry);
  }
  // FLANN's randomized trees draw from std::rand: seed it, one build at a time.
  static std::mutex flann_mutex;
  std::lock_guard<std::mutex> lock(flann_mutex);
  for (auto& [category, entries] : members) {
    auto forest = std::make_unique<Forest>();
    forest->entries = std::move(entries);
    forest->data.resize(forest->entries.size() * header.dims);
    for (size_t i = 0; i < forest->entries.size(); ++i) {
      std::memcpy(&forest->data[i * header.dims],
                  &index->descriptors_[static_cast<size_t>(forest->entries[i]) * header.dims],
                  header.dims * sizeof(float));
    }
    std::srand(kTreeSeed);
    forest->index = std::make_unique<flann::Index<flann::L2<float>>>(
        flann::Matrix<float>(forest->data.data(), forest->entries.size(), header.dims),
        flann::KDTreeIndexParams(options.trees));
    forest->index->buildIndex();
    index->forests_[category] = std::move(forest);
  }
  return index;
}

absl::StatusOr<RetrievalResult> MaskIndex::Retrieve(const RetrievalRequest& request) const {
  DMASK_RETURN_IF_ERROR(CheckRetrievalRequest(cache_, request));
  const Forest& forest = *forests_.at(request.category);
  const int mask_size = cache_.options().mask_size;
  std::vector<float> descriptor =
      MaskDescriptor(request.packed_query, mask_size, options_.descriptor_side);
  const size_t wanted = std::min(forest.entries.size(), static_cast<size_t>(options_.shortlist));
  std::vector<std::vector<size_t>> neighbours;
  std::vector<std::vector<float>> distances;
  forest.index->knnSearch(flann::Matrix<float>(descriptor.data(), 1, static_cast<size_t>(dims_)),
                          neighbours, distances, wanted, flann::SearchParams(options_.checks));

  TemplateMatchOptions matching = options_.matching;
  matching.mask_size = mask_size;
  const TemplateMatcher matcher(matching);
  const TemplateMatcher::Query query = matcher.Prepare(request.packed_query);
  const int views = cache_.options().grid.views();
  std::vector<ScoredEntry> scored;
  scored.reserve(neighbours[0].size());
  for (const size_t position : neighbours[0]) {
    const int64_t entry = forest.entries[position];
    DMASK_ASSIGN_OR_RETURN(const uint8_t* mask,
                           cache_.Mask(entry / views, static_cast<int>(entry % views)));
    scored.push_back({entry, matcher.Score(query, mask)});
  }
  return RankScoredEntries(cache_, std::move(scored), request.top_k);
}

}  // namespace dmask
