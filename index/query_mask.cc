#include "index/query_mask.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "renderer/mask.h"
#include "util/file.h"
#include "util/status.h"

namespace dmask {
namespace {

// Overlaps of output cells [origin + i·step, origin + (i+1)·step) with the
// input cells [x, x + 1), x in [0, count): for every output cell, its
// (input index, overlap length) pairs.
std::vector<std::vector<std::pair<int, double>>> Overlaps(double origin, double step, int outputs,
                                                          int count) {
  std::vector<std::vector<std::pair<int, double>>> overlaps(static_cast<size_t>(outputs));
  for (int i = 0; i < outputs; ++i) {
    const double begin = origin + i * step;
    const double end = begin + step;
    const int first = std::max(0, static_cast<int>(std::floor(begin)));
    const int last = std::min(count - 1, static_cast<int>(std::ceil(end)) - 1);
    for (int x = first; x <= last; ++x) {
      const double overlap = std::min(end, x + 1.0) - std::max(begin, static_cast<double>(x));
      if (overlap > 0) overlaps[static_cast<size_t>(i)].emplace_back(x, overlap);
    }
  }
  return overlaps;
}

// PNG keeps its size in the IHDR chunk at bytes 16..23: read it before
// decoding, so that a huge image is refused without allocating it.
bool PngSize(const std::string& encoded, int64_t* width, int64_t* height) {
  static const char kSignature[] = "\x89PNG\r\n\x1a\n";
  if (encoded.size() < 24 || encoded.compare(0, 8, kSignature, 8) != 0) return false;
  auto big_endian = [&encoded](size_t at) {
    int64_t value = 0;
    for (size_t k = 0; k < 4; ++k) value = value * 256 + static_cast<uint8_t>(encoded[at + k]);
    return value;
  };
  *width = big_endian(16);
  *height = big_endian(20);
  return true;
}

}  // namespace

absl::Status QueryMaskOptions::Check() const {
  if (mask_size < 8 || mask_size > 1024) {
    return absl::InvalidArgumentError(
        absl::StrCat("mask size must be in 8..1024, got ", mask_size));
  }
  if (max_pixels < 1) return absl::InvalidArgumentError("max_pixels must be positive");
  return absl::OkStatus();
}

namespace {

// The object's pixels of a mask image (grey ≥ 128) as 0/1, after checking
// its type and size.
absl::StatusOr<cv::Mat1b> BinaryMask(const cv::Mat& image, const QueryMaskOptions& options) {
  DMASK_RETURN_IF_ERROR(options.Check());
  if (image.empty()) return absl::InvalidArgumentError("mask image has no pixels");
  if (image.depth() != CV_8U ||
      (image.channels() != 1 && image.channels() != 3 && image.channels() != 4)) {
    return absl::InvalidArgumentError("mask image must be 8-bit grey, colour or colour with alpha");
  }
  if (static_cast<int64_t>(image.rows) * image.cols > options.max_pixels) {
    return absl::ResourceExhaustedError(absl::StrCat("mask image of ", image.cols, "x", image.rows,
                                                     " is over the limit of ", options.max_pixels,
                                                     " pixels"));
  }
  cv::Mat grey = image;
  if (image.channels() == 3) cv::cvtColor(image, grey, cv::COLOR_BGR2GRAY);
  if (image.channels() == 4) cv::cvtColor(image, grey, cv::COLOR_BGRA2GRAY);
  cv::Mat1b binary;
  cv::threshold(grey, binary, 127, 1, cv::THRESH_BINARY);
  if (cv::countNonZero(binary) == 0) {
    return absl::InvalidArgumentError("mask is empty: no pixel is 128 or brighter");
  }
  return binary;
}

}  // namespace

absl::StatusOr<std::vector<uint8_t>> NormalizeMask(const cv::Mat& image,
                                                   const QueryMaskOptions& options) {
  DMASK_ASSIGN_OR_RETURN(const cv::Mat1b binary, BinaryMask(image, options));
  const cv::Rect box = cv::boundingRect(binary);
  const int size = options.mask_size;
  const double side = std::max(box.width, box.height);
  const double step = side / size;
  // Symmetric padding: the square is centred on the box (offsets may be half
  // pixels).
  const auto columns = Overlaps(-(side - box.width) / 2, step, size, box.width);
  const auto rows = Overlaps(-(side - box.height) / 2, step, size, box.height);
  // Horizontal pass over the box's rows, then vertical.
  std::vector<double> across(static_cast<size_t>(box.height) * size, 0.0);
  for (int y = 0; y < box.height; ++y) {
    const uint8_t* row = binary.ptr<uint8_t>(box.y + y) + box.x;
    double* out = &across[static_cast<size_t>(y) * size];
    for (int i = 0; i < size; ++i) {
      double sum = 0;
      for (const auto& [x, weight] : columns[static_cast<size_t>(i)]) sum += weight * row[x];
      out[i] = sum;
    }
  }
  cv::Mat1b result(size, size, uint8_t{0});
  const double half_cell = 0.5 * step * step;
  for (int j = 0; j < size; ++j) {
    for (int i = 0; i < size; ++i) {
      double covered = 0;
      for (const auto& [y, weight] : rows[static_cast<size_t>(j)]) {
        covered += weight * across[static_cast<size_t>(y) * size + i];
      }
      // A relative tolerance, so that exactly half is "at least half".
      if (covered >= half_cell * (1 - 1e-12)) result(j, i) = 1;
    }
  }
  std::vector<uint8_t> packed(PackedMaskBytes(size));
  PackMask(result, packed.data());
  return packed;
}

absl::StatusOr<MaskCut> CutByBorder(const cv::Mat& image, const QueryMaskOptions& options) {
  DMASK_ASSIGN_OR_RETURN(const cv::Mat1b binary, BinaryMask(image, options));
  const cv::Rect box = cv::boundingRect(binary);
  MaskCut cut;
  cut.left = box.x <= 1;
  cut.top = box.y <= 1;
  cut.right = box.x + box.width >= image.cols - 1;
  cut.bottom = box.y + box.height >= image.rows - 1;
  cut.width = box.width;
  cut.height = box.height;
  return cut;
}

absl::StatusOr<cv::Mat> DecodeImage(const std::string& encoded, const std::string& name,
                                    const QueryMaskOptions& options, int flags) {
  if (encoded.empty()) return absl::InvalidArgumentError(absl::StrCat("'", name, "' is empty"));
  if (encoded.size() > options.max_file_bytes) {
    return absl::ResourceExhaustedError(absl::StrCat(
        "'", name, "' has ", encoded.size(), " bytes, over the limit of ", options.max_file_bytes));
  }
  int64_t width = 0, height = 0;
  if (PngSize(encoded, &width, &height) && width * height > options.max_pixels) {
    return absl::ResourceExhaustedError(absl::StrCat("'", name, "' is ", width, "x", height,
                                                     ", over the limit of ", options.max_pixels,
                                                     " pixels"));
  }
  cv::Mat image;
  try {
    image = cv::imdecode(
        cv::Mat(1, static_cast<int>(encoded.size()), CV_8U, const_cast<char*>(encoded.data())),
        flags);
  } catch (const cv::Exception& error) {
    return absl::InvalidArgumentError(absl::StrCat("cannot decode '", name, "': ", error.what()));
  }
  if (image.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat("cannot decode '", name, "': not an image OpenCV reads, or damaged"));
  }
  if (static_cast<int64_t>(image.cols) * image.rows > options.max_pixels) {
    return absl::ResourceExhaustedError(absl::StrCat("'", name, "' is ", image.cols, "x",
                                                     image.rows, ", over the limit of ",
                                                     options.max_pixels, " pixels"));
  }
  if (image.depth() == CV_16U) image.convertTo(image, CV_8U, 1.0 / 257);
  return image;
}

absl::StatusOr<std::vector<uint8_t>> DecodeAndNormalizeMask(const std::string& encoded,
                                                            const std::string& name,
                                                            const QueryMaskOptions& options) {
  DMASK_ASSIGN_OR_RETURN(const cv::Mat image,
                         DecodeImage(encoded, name, options, cv::IMREAD_UNCHANGED));
  auto normalized = NormalizeMask(image, options);
  if (!normalized.ok()) {
    return absl::Status(normalized.status().code(),
                        absl::StrCat("'", name, "': ", normalized.status().message()));
  }
  return normalized;
}

absl::StatusOr<cv::Mat> ReadMaskImage(const std::string& path, const QueryMaskOptions& options) {
  DMASK_ASSIGN_OR_RETURN(std::string encoded, ReadFile(path, options.max_file_bytes));
  return DecodeImage(encoded, path, options, cv::IMREAD_UNCHANGED);
}

absl::StatusOr<std::vector<uint8_t>> ReadAndNormalizeMask(const std::string& path,
                                                          const QueryMaskOptions& options) {
  DMASK_ASSIGN_OR_RETURN(std::string encoded, ReadFile(path, options.max_file_bytes));
  return DecodeAndNormalizeMask(encoded, path, options);
}

}  // namespace dmask
