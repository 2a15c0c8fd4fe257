#include "index/template_matcher.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "renderer/mask.h"
#include "util/check.h"

namespace dmask {
namespace {

// Area resampling of `from` pixels to `to` in integers: an input pixel is
// `to` units wide and an output pixel `from` units, so every overlap is a
// whole number of units.
struct AreaTaps {
  int first = 0;                 // first input pixel
  std::vector<int32_t> overlap;  // units of input pixels first, first + 1, ...; all > 0
};

std::vector<AreaTaps> AreaWeights(int from, int to) {
  std::vector<AreaTaps> taps(static_cast<size_t>(to));
  for (int i = 0; i < to; ++i) {
    const int64_t start = static_cast<int64_t>(i) * from, end = start + from;  // output units
    AreaTaps& tap = taps[static_cast<size_t>(i)];
    tap.first = static_cast<int>(start / to);
    for (int pixel = tap.first; pixel < from; ++pixel) {
      const int64_t pixel_start = static_cast<int64_t>(pixel) * to;
      if (pixel_start >= end) break;
      tap.overlap.push_back(
          static_cast<int32_t>(std::min(end, pixel_start + to) - std::max(start, pixel_start)));
    }
  }
  return taps;
}

// A 0/255 S×S mask reduced to n×n by area (OpenCV's INTER_AREA), a pixel set
// (1) when at least half of it is covered; exact, in integers. Rows first:
// those sums run over whole rows and vectorize.
cv::Mat1b ReduceMask(const cv::Mat1b& full, int side) {
  const int from = full.cols;
  const std::vector<AreaTaps> taps = AreaWeights(from, side);
  std::vector<int32_t> down(static_cast<size_t>(from));
  const int64_t whole = static_cast<int64_t>(from) * from;  // 2·area ≥ from² ⇔ half covered
  cv::Mat1b bits(side, side);
  for (int y = 0; y < side; ++y) {
    const AreaTaps& tap = taps[static_cast<size_t>(y)];
    std::fill(down.begin(), down.end(), 0);
    for (size_t t = 0; t < tap.overlap.size(); ++t) {
      const uint8_t* pixels = full.ptr<uint8_t>(tap.first + static_cast<int>(t));
      const int32_t weight = tap.overlap[t];
      for (int x = 0; x < from; ++x) down[x] += pixels[x] != 0 ? weight : 0;
    }
    for (int x = 0; x < side; ++x) {
      const AreaTaps& across = taps[static_cast<size_t>(x)];
      int64_t area = 0;
      for (size_t t = 0; t < across.overlap.size(); ++t) {
        area += static_cast<int64_t>(across.overlap[t]) * down[across.first + t];
      }
      bits(y, x) = 2 * area >= whole ? 1 : 0;
    }
  }
  return bits;
}

// An image row of up to 128 pixels as two words, column x in bit x.
struct RowBits {
  uint64_t low = 0, high = 0;

  // Bits [dx, dx + 64).
  uint64_t From(int dx) const {
    if (dx == 0) return low;
    if (dx >= 64) return high >> (dx - 64);
    return (low >> dx) | (high << (64 - dx));
  }
};

RowBits RowOf(const cv::Mat1b& bits, int row) {
  RowBits word;
  const uint8_t* pixels = bits.ptr<uint8_t>(row);
  for (int x = 0; x < std::min(bits.cols, 64); ++x) {
    word.low |= static_cast<uint64_t>(pixels[x]) << x;
  }
  for (int x = 64; x < bits.cols; ++x) word.high |= static_cast<uint64_t>(pixels[x]) << (x - 64);
  return word;
}

uint64_t LowBits(int n) { return n >= 64 ? ~uint64_t{0} : (uint64_t{1} << n) - 1; }

// Σ popcount(a[i] & b[i]): the inner loop of every score.
inline __attribute__((always_inline)) int64_t AndCount(const uint64_t* a, const uint64_t* b,
                                                       int n) {
  int64_t count = 0;
  for (int i = 0; i < n; ++i) count += __builtin_popcountll(a[i] & b[i]);
  return count;
}

// The body of every score, compiled twice below.
inline __attribute__((always_inline)) float BestScoreBody(const TemplateMatcher::Query& query,
                                                          const uint64_t* gallery, int size) {
  // The best ratio num² / (template count · window count), one sqrt at the end.
  double best = 0;
  auto consider = [&best](int64_t overlap, int64_t template_count, int64_t window_count) {
    const double denominator =
        static_cast<double>(template_count) * static_cast<double>(window_count);
    if (denominator > 0) {
      best =
          std::max(best, static_cast<double>(overlap) * static_cast<double>(overlap) / denominator);
    }
  };
  int64_t gallery_count = 0;
  for (int r = 0; r < size; ++r) gallery_count += __builtin_popcountll(gallery[r]);
  int32_t column_counts[64];
  for (const TemplateMatcher::Query::Scale& scale : query.scales) {
    const int n = scale.side;
    if (n <= size) {
      // The query slides over the gallery mask.
      for (int dx = 0; dx < scale.shifts; ++dx) {
        const uint64_t window = LowBits(n) << dx;
        for (int r = 0; r < size; ++r) column_counts[r] = __builtin_popcountll(gallery[r] & window);
        int64_t window_count = 0;
        for (int r = 0; r < n; ++r) window_count += column_counts[r];
        const uint64_t* rows = &scale.rows[static_cast<size_t>(dx) * n];
        for (int dy = 0; dy < scale.shifts; ++dy) {
          consider(AndCount(rows, gallery + dy, n), scale.query_count, window_count);
          if (dy + n < size) window_count += column_counts[dy + n] - column_counts[dy];
        }
      }
    } else {
      // The gallery mask slides over the query.
      for (int dx = 0; dx < scale.shifts; ++dx) {
        const uint64_t* rows = &scale.rows[static_cast<size_t>(dx) * n];
        for (int dy = 0; dy < scale.shifts; ++dy) {
          consider(AndCount(gallery, rows + dy, size), gallery_count,
                   scale.window_counts[dy * scale.shifts + dx]);
        }
      }
    }
  }
  return static_cast<float>(std::sqrt(best));
}

// With AVX-512's vector popcount (about 3× faster here), and without.
__attribute__((target("avx512f,avx512vl,avx512vpopcntdq,popcnt"))) float BestScoreAvx512(
    const TemplateMatcher::Query& query, const uint64_t* gallery, int size) {
  return BestScoreBody(query, gallery, size);
}

__attribute__((target("popcnt"))) float BestScorePopcnt(const TemplateMatcher::Query& query,
                                                        const uint64_t* gallery, int size) {
  return BestScoreBody(query, gallery, size);
}

using BestScoreFunction = float (*)(const TemplateMatcher::Query&, const uint64_t*, int);

BestScoreFunction PickBestScore() {
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx512vpopcntdq") && __builtin_cpu_supports("avx512vl")) {
    return BestScoreAvx512;
  }
  return BestScorePopcnt;
}

}  // namespace

absl::Status TemplateMatchOptions::Check() const {
  if (match_size < 8 || match_size > 64) {
    return absl::InvalidArgumentError(
        absl::StrCat("template matching size must be in 8..64, got ", match_size));
  }
  if (scales.empty()) return absl::InvalidArgumentError("template matching needs a scale");
  for (const double scale : scales) {
    if (!(scale >= 0.5 && scale <= 2.0)) {
      return absl::InvalidArgumentError(
          absl::StrCat("template matching scales must be in 0.5..2, got ", scale));
    }
  }
  return absl::OkStatus();
}

void ReduceMaskRows(const uint8_t* packed, int mask_size, int size, uint64_t* rows) {
  const cv::Mat1b bits = ReduceMask(UnpackMask(packed, mask_size), size);
  for (int y = 0; y < size; ++y) rows[y] = RowOf(bits, y).low;
}

TemplateMatcher::TemplateMatcher(const TemplateMatchOptions& options) : options_(options) {
  DMASK_CHECK(options.Check().ok());
}

TemplateMatcher::Query TemplateMatcher::Prepare(const uint8_t* packed_query, int mask_size) const {
  const int size = options_.match_size;
  const cv::Mat1b full = UnpackMask(packed_query, mask_size);
  Query query;
  const cv::Mat1b at_size = ReduceMask(full, size);
  query.rows.resize(static_cast<size_t>(size));
  for (int r = 0; r < size; ++r) query.rows[r] = RowOf(at_size, r).low;
  for (const double scale : options_.scales) {
    Query::Scale prepared;
    const int n = std::max(1, static_cast<int>(std::lround(scale * size)));
    const cv::Mat1b bits = n == size ? at_size : ReduceMask(full, n);
    std::vector<RowBits> rows(static_cast<size_t>(n));
    for (int r = 0; r < n; ++r) rows[r] = RowOf(bits, r);
    prepared.side = n;
    prepared.shifts = std::abs(size - n) + 1;
    const int shifts = prepared.shifts;
    prepared.rows.resize(static_cast<size_t>(shifts) * static_cast<size_t>(n));
    if (n <= size) {
      prepared.query_count = cv::countNonZero(bits);
      for (int dx = 0; dx < shifts; ++dx) {
        for (int r = 0; r < n; ++r) prepared.rows[dx * n + r] = rows[r].low << dx;
      }
    } else {
      for (int dx = 0; dx < shifts; ++dx) {
        for (int r = 0; r < n; ++r) prepared.rows[dx * n + r] = rows[r].From(dx) & LowBits(size);
      }
      prepared.window_counts.resize(static_cast<size_t>(shifts) * static_cast<size_t>(shifts));
      for (int dx = 0; dx < shifts; ++dx) {
        const uint64_t* column = &prepared.rows[static_cast<size_t>(dx) * n];
        int32_t count = 0;
        for (int r = 0; r < size; ++r) count += __builtin_popcountll(column[r]);
        for (int dy = 0; dy < shifts; ++dy) {
          prepared.window_counts[dy * shifts + dx] = count;
          if (dy + size < n) {
            count += __builtin_popcountll(column[dy + size]) - __builtin_popcountll(column[dy]);
          }
        }
      }
    }
    query.scales.push_back(std::move(prepared));
  }
  return query;
}

float TemplateMatcher::Score(const Query& query, const uint64_t* gallery_rows) const {
  static const BestScoreFunction best_score = PickBestScore();
  return best_score(query, gallery_rows, options_.match_size);
}

}  // namespace dmask
