#pragma once

// The feature file: mid-level features of every image of a dataset, computed
// once and reused by training, as the paper stores them. One file, random
// access (memory-mapped; record i at a fixed offset), checksummed per record
// and for the header, so a damaged file is found, record by record.
//
//   "DMFEAT01"  uint32 JSON length  JSON header  uint64 header checksum
//   zero padding to 64 bytes  then `count` records of
//   channels·side·side float32 (little-endian) + uint64 checksum (XXH3-64)
//
// The header names the encoders (task, file, content hash), the channel
// order (the encoders' 8 channels each, in the order given), and for each
// record the image it came from. Writing goes to a temporary file renamed
// over the target on Commit(), so a reader never sees half a file.

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "midlevel/object_crop.h"
#include "util/file.h"

namespace dmask {

struct FeatureFileHeader {
  std::vector<std::string> tasks;                     // per encoder, in channel order
  nlohmann::json encoders = nlohmann::json::array();  // [{task, path, hash}]
  int channels = 0;                                   // 8 per encoder
  int side = 16;
  double margin = ObjectCropOptions().margin;  // the crop's side over the box's larger side
  std::vector<std::string> images;             // record i's image, as the annotations name it
  std::string source;                          // the dataset (root and annotation file)
  bool mirrored = false;  // each crop mirrored left-right before the encoders (--mirror)

  size_t record_floats() const { return static_cast<size_t>(channels) * side * side; }
};

// Not thread safe.
class FeatureFileWriter {
 public:
  absl::Status Open(const std::string& path, const FeatureFileHeader& header);
  // Appends the next record: record_floats() floats.
  absl::Status Append(const float* features);
  absl::Status Commit();  // fails unless every record was appended

 private:
  AtomicFileWriter file_;
  FeatureFileHeader header_;
  size_t appended_ = 0;
};

// Thread safe once open.
class FeatureFile {
 public:
  static absl::StatusOr<FeatureFile> Open(const std::string& path);

  const FeatureFileHeader& header() const { return header_; }
  size_t size() const { return header_.images.size(); }
  // Copies record i (record_floats() floats) into `out` after checking it.
  absl::Status Read(size_t index, float* out) const;
  // Checks every record; the error names the first damaged one.
  absl::Status Verify() const;

 private:
  MappedFile file_;
  FeatureFileHeader header_;
  size_t records_offset_ = 0;
};

}  // namespace dmask
