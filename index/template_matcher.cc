#include "index/template_matcher.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "renderer/mask.h"
#include "util/check.h"

namespace dmask {
namespace {

// Set pixels of a packed S×S mask reduced to n×n by area, as 0/1.
cv::Mat1b ReduceMask(const uint8_t* packed, int mask_size, int side) {
  cv::Mat1f full;
  UnpackMask(packed, mask_size).convertTo(full, CV_32F, 1.0 / 255);
  cv::Mat1f reduced;
  cv::resize(full, reduced, cv::Size(side, side), 0, 0, cv::INTER_AREA);
  cv::Mat1b bits(side, side);
  for (int y = 0; y < side; ++y) {
    for (int x = 0; x < side; ++x) bits(y, x) = reduced(y, x) >= 0.5f ? 1 : 0;
  }
  return bits;
}

// Bits [first, first + 64) of an image row, column first + j in bit j.
uint64_t RowWord(const cv::Mat1b& bits, int row, int first) {
  uint64_t word = 0;
  const int end = std::min(bits.cols, first + 64);
  for (int x = first; x < end; ++x) word |= static_cast<uint64_t>(bits(row, x)) << (x - first);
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
  const cv::Mat1b bits = ReduceMask(packed, mask_size, size);
  for (int y = 0; y < size; ++y) rows[y] = RowWord(bits, y, 0);
}

TemplateMatcher::TemplateMatcher(const TemplateMatchOptions& options) : options_(options) {
  DMASK_CHECK(options.Check().ok());
}

TemplateMatcher::Query TemplateMatcher::Prepare(const uint8_t* packed_query, int mask_size) const {
  const int size = options_.match_size;
  Query query;
  for (const double scale : options_.scales) {
    Query::Scale prepared;
    const int n = std::max(1, static_cast<int>(std::lround(scale * size)));
    const cv::Mat1b bits = ReduceMask(packed_query, mask_size, n);
    prepared.side = n;
    prepared.shifts = std::abs(size - n) + 1;
    prepared.rows.resize(static_cast<size_t>(prepared.shifts) * static_cast<size_t>(n));
    if (n <= size) {
      prepared.query_count = cv::countNonZero(bits);
      for (int dx = 0; dx < prepared.shifts; ++dx) {
        for (int r = 0; r < n; ++r) prepared.rows[dx * n + r] = RowWord(bits, r, 0) << dx;
      }
    } else {
      const int shifts = prepared.shifts;
      for (int dx = 0; dx < shifts; ++dx) {
        for (int r = 0; r < n; ++r) {
          prepared.rows[dx * n + r] = RowWord(bits, r, dx) & LowBits(size);
        }
      }
      prepared.window_counts.resize(static_cast<size_t>(shifts) * static_cast<size_t>(shifts));
      for (int dx = 0; dx < shifts; ++dx) {
        for (int dy = 0; dy < shifts; ++dy) {
          int32_t count = 0;
          for (int r = dy; r < dy + size; ++r) {
            count += __builtin_popcountll(prepared.rows[dx * n + r]);
          }
          prepared.window_counts[dy * shifts + dx] = count;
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
