#include "index/query_mask.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <string_view>

#include "absl/strings/str_cat.h"
#include "codec/image_io.h"
#include "index/grey_png.h"
#include "renderer/mask.h"
#include "util/file.h"
#include "util/object_mask.h"
#include "util/status.h"

namespace dmask {
namespace {

// How output cells [origin + i·step, origin + (i+1)·step) of a normalized
// mask cover the input cells [x, x + 1), x in [0, count): the inputs each
// covers whole, and the shares of its two partly covered ends.
struct Cover {
  int whole_begin = 0, whole_end = 0;  // covered whole: [whole_begin, whole_end)
  int low = 0, high = 0;               // the partly covered cells at each end
  double low_share = 0, high_share = 0;
};

std::vector<Cover> Covers(double origin, double step, int outputs, int count) {
  std::vector<Cover> covers(static_cast<size_t>(outputs));
  for (int i = 0; i < outputs; ++i) {
    const double begin = std::max(0.0, origin + i * step);
    const double end = std::min(static_cast<double>(count), origin + (i + 1) * step);
    Cover& cover = covers[static_cast<size_t>(i)];
    if (!(end > begin)) continue;
    const int low = static_cast<int>(std::floor(begin));
    const int high = static_cast<int>(std::floor(end));
    if (low == high) {  // within one input cell
      cover.low = low;
      cover.low_share = end - begin;
      continue;
    }
    cover.low = low;
    cover.low_share = (low + 1) - begin;
    cover.whole_begin = low + 1;
    cover.whole_end = high;
    if (high < count) {
      cover.high = high;
      cover.high_share = end - high;
    }
  }
  return covers;
}

// The object's pixels are those of grey level 128 and up (kObjectGreyLevel):
// exactly the bytes whose high bit is set, so eight pixels are tested at once.
static_assert(kObjectGreyLevel == 128, "the high-bit tests below assume grey level 128");
constexpr uint64_t kHighBits = 0x8080808080808080ULL;

// 1 for an object pixel, else 0.
int IsObject(uint8_t grey) { return grey >> 7; }

// The first object pixel of row[begin, end), or `end`.
int FirstObjectPixel(const uint8_t* row, int begin, int end) {
  int x = begin;
  for (uint64_t word = 0; x + 8 <= end; x += 8) {
    std::memcpy(&word, row + x, 8);
    if ((word & kHighBits) != 0) break;
  }
  for (; x < end; ++x) {
    if (IsObject(row[x])) return x;
  }
  return end;
}

// The last object pixel of row[begin, end), or begin − 1.
int LastObjectPixel(const uint8_t* row, int begin, int end) {
  int x = end;
  for (uint64_t word = 0; x - 8 >= begin; x -= 8) {
    std::memcpy(&word, row + x - 8, 8);
    if ((word & kHighBits) != 0) break;
  }
  for (; x > begin; --x) {
    if (IsObject(row[x - 1])) return x - 1;
  }
  return begin - 1;
}

// The box of the object's pixels; empty when there are none.
cv::Rect ObjectBox(const cv::Mat1b& grey) {
  int x_low = grey.cols, x_high = -1, y_low = -1, y_high = -1;
  for (int y = 0; y < grey.rows; ++y) {
    const uint8_t* row = grey.ptr<uint8_t>(y);
    const int first = FirstObjectPixel(row, 0, grey.cols);
    if (first == grey.cols) continue;
    if (y_low < 0) y_low = y;
    y_high = y;
    x_low = std::min(x_low, first);
    // Only a pixel right of the box so far can widen it.
    x_high = std::max(x_high, LastObjectPixel(row, std::max(first, x_high + 1), grey.cols));
  }
  if (y_low < 0) return cv::Rect();
  return cv::Rect(x_low, y_low, x_high - x_low + 1, y_high - y_low + 1);
}

// Whether `encoded` starts as a file of the formats dmask decodes does. Given
// anything else, cv::imdecode tries DICOM, GDAL's many formats and more, and
// GDCM aborts the process on some damaged input (found by
// tests/fuzz/mask_decode_fuzzer).
bool IsReadFormat(const std::string& encoded) {
  using std::literals::string_view_literals::operator""sv;
  const std::string_view file(encoded);
  auto starts = [&file](std::string_view magic, size_t at = 0) {
    return file.size() >= at + magic.size() && file.substr(at, magic.size()) == magic;
  };
  return IsPng(file) || starts("\xff\xd8\xff"sv) || starts("BM"sv) || starts("II*\0"sv) ||
         starts("MM\0*"sv) || (starts("RIFF"sv) && starts("WEBP"sv, 8)) ||
         (file.size() >= 2 && file[0] == 'P' && file[1] >= '1' && file[1] <= '6');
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

// A mask image's grey levels (colour converted), after checking its type and
// size, and the box of its object's pixels. Fails when there are none.
struct GreyMask {
  cv::Mat1b grey;
  cv::Rect box;
};

absl::StatusOr<GreyMask> ReadGreyMask(const cv::Mat& image, const QueryMaskOptions& options) {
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
  GreyMask mask;
  if (image.channels() == 1) mask.grey = image;
  if (image.channels() == 3) cv::cvtColor(image, mask.grey, cv::COLOR_BGR2GRAY);
  if (image.channels() == 4) cv::cvtColor(image, mask.grey, cv::COLOR_BGRA2GRAY);
  mask.box = ObjectBox(mask.grey);
  if (mask.box.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat("mask is empty: no pixel is ", kObjectGreyLevel, " or brighter"));
  }
  return mask;
}

}  // namespace

absl::StatusOr<std::vector<uint8_t>> NormalizeMask(const cv::Mat& image,
                                                   const QueryMaskOptions& options) {
  DMASK_ASSIGN_OR_RETURN(const GreyMask mask, ReadGreyMask(image, options));
  const cv::Rect& box = mask.box;
  const int size = options.mask_size;
  const double side = std::max(box.width, box.height);
  const double step = side / size;
  // Symmetric padding: the square is centred on the box (offsets may be half
  // pixels).
  const std::vector<Cover> columns = Covers(-(side - box.width) / 2, step, size, box.width);
  const std::vector<Cover> rows = Covers(-(side - box.height) / 2, step, size, box.height);
  // For each output row: the object's area in each of the box's columns
  // over the rows it covers (a vertical pass over whole rows, vectorized),
  // then each output cell's area over the columns it covers.
  auto box_row = [&](int y) { return mask.grey.ptr<uint8_t>(box.y + y) + box.x; };
  const size_t width = static_cast<size_t>(box.width);
  std::vector<int32_t> whole(width);
  std::vector<double> column(width);
  cv::Mat1b result(size, size, uint8_t{0});
  const double half_cell = 0.5 * step * step;
  for (int j = 0; j < size; ++j) {
    const Cover& cover = rows[static_cast<size_t>(j)];
    std::fill(whole.begin(), whole.end(), 0);
    for (int y = cover.whole_begin; y < cover.whole_end; ++y) {
      const uint8_t* row = box_row(y);
      for (size_t x = 0; x < width; ++x) whole[x] += IsObject(row[x]);
    }
    const uint8_t* low = box_row(cover.low);
    const uint8_t* high = box_row(cover.high);
    for (size_t x = 0; x < width; ++x) {
      column[x] =
          whole[x] + cover.low_share * IsObject(low[x]) + cover.high_share * IsObject(high[x]);
    }
    for (int i = 0; i < size; ++i) {
      const Cover& across = columns[static_cast<size_t>(i)];
      double covered = across.low_share * column[static_cast<size_t>(across.low)] +
                       across.high_share * column[static_cast<size_t>(across.high)];
      for (int x = across.whole_begin; x < across.whole_end; ++x) {
        covered += column[static_cast<size_t>(x)];
      }
      // A relative tolerance, so that exactly half is "at least half".
      if (covered >= half_cell * (1 - 1e-12)) result(j, i) = 1;
    }
  }
  std::vector<uint8_t> packed(PackedMaskBytes(size));
  PackMask(result, packed.data());
  return packed;
}

CutWindow WindowForCut(double x_low, double x_high, double y_top, double y_bottom,
                       const MaskCut& cut) {
  const double width = x_high - x_low, height = y_bottom - y_top;
  // Box units per query pixel.
  double scale = 0;
  if (!cut.top && !cut.bottom) {
    scale = height / cut.height;
  } else if (!cut.left && !cut.right) {
    scale = width / cut.width;
  } else {
    scale = std::min(width / cut.width, height / cut.height);
  }
  CutWindow window;
  window.shown_width = scale * cut.width;
  window.shown_height = scale * cut.height;
  window.shown_left = 0.5 * (x_low + x_high - window.shown_width);
  if (!cut.left) {
    window.shown_left = x_low;
  } else if (!cut.right) {
    window.shown_left = x_high - window.shown_width;
  }
  window.shown_top = 0.5 * (y_top + y_bottom - window.shown_height);
  if (!cut.top) {
    window.shown_top = y_top;
  } else if (!cut.bottom) {
    window.shown_top = y_bottom - window.shown_height;
  }
  window.side = scale * std::max(cut.width, cut.height);
  window.left = window.shown_left + 0.5 * window.shown_width - 0.5 * window.side;
  window.top = window.shown_top + 0.5 * window.shown_height - 0.5 * window.side;
  return window;
}

absl::StatusOr<MaskCut> CutByBorder(const cv::Mat& image, const QueryMaskOptions& options) {
  DMASK_ASSIGN_OR_RETURN(const GreyMask mask, ReadGreyMask(image, options));
  const cv::Rect& box = mask.box;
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
  if (!IsReadFormat(encoded)) {
    return absl::InvalidArgumentError(
        absl::StrCat("cannot decode '", name, "': not a PNG, JPEG, BMP, TIFF, WebP or PNM image"));
  }
  uint32_t width = 0, height = 0;
  if (PngSize(encoded, &width, &height) &&
      uint64_t{width} * height > static_cast<uint64_t>(options.max_pixels)) {
    return absl::ResourceExhaustedError(absl::StrCat("'", name, "' is ", width, "x", height,
                                                     ", over the limit of ", options.max_pixels,
                                                     " pixels"));
  }
  if (flags == cv::IMREAD_UNCHANGED || flags == cv::IMREAD_GRAYSCALE) {
    std::optional<cv::Mat1b> grey = DecodePlainGreyPng(encoded, options.max_pixels);
    if (grey) return cv::Mat(*grey);
  }
  absl::StatusOr<cv::Mat> decoded = DecodeImageBytes(encoded, flags);
  if (!decoded.ok()) {
    return absl::Status(decoded.status().code(),
                        absl::StrCat("cannot decode '", name, "': ", decoded.status().message()));
  }
  cv::Mat image = *std::move(decoded);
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
