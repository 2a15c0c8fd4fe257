#include "cache/export.h"

#include <sys/stat.h>

#include <cerrno>
#include <cstring>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"
#include "codec/image_io.h"
#include "renderer/mask.h"
#include "util/file.h"
#include "util/status.h"

namespace dmask {

std::string ExportName(const std::string& id) { return absl::StrReplaceAll(id, {{"/", "__"}}); }

absl::Status WriteGridPngs(const uint8_t* grid, const DMaskOptions& options,
                           const std::string& directory) {
  DMASK_RETURN_IF_ERROR(MakeDirectories(directory));
  for (int a = 0; a < options.grid.azimuth_bins; ++a) {
    for (int e = 0; e < options.grid.elevation_bins; ++e) {
      const uint8_t* mask =
          grid + options.mask_bytes() * static_cast<size_t>(options.grid.ViewIndex(a, e));
      DMASK_RETURN_IF_ERROR(
          WriteImage(absl::StrCat(directory, "/azimuth_", a, "_Elevation", e, ".png"),
                     UnpackMask(mask, options.mask_size)));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<int64_t> ExportPngs(const CacheReader& cache, const std::string& directory) {
  int64_t files = 0;
  for (int64_t i = 0; i < cache.model_count(); ++i) {
    const CachedModel& model = cache.model(i);
    DMASK_ASSIGN_OR_RETURN(const uint8_t* grid, cache.Grid(i));
    DMASK_RETURN_IF_ERROR(
        WriteGridPngs(grid, cache.options(),
                      absl::StrCat(directory, "/", model.category, "/", ExportName(model.id))));
    files += cache.options().grid.views();
  }
  return files;
}

cv::Mat3b ContactSheet(const uint8_t* grid, const DMaskOptions& options, const std::string& title) {
  const int size = options.mask_size;
  const int gap = 4;
  const int label = 18;
  const int columns = options.grid.azimuth_bins;
  const int rows = options.grid.elevation_bins;
  const int width = label * 3 + columns * (size + gap) + gap;
  const int height = 28 + label + rows * (size + gap) + gap;
  cv::Mat3b sheet(height, width, cv::Vec3b(40, 40, 40));
  const cv::Scalar text_color(230, 230, 230);
  cv::putText(sheet, title, cv::Point(gap, 20), cv::FONT_HERSHEY_SIMPLEX, 0.55, text_color, 1,
              cv::LINE_AA);
  for (int a = 0; a < columns; ++a) {
    const int x = label * 3 + gap + a * (size + gap);
    char text[32];
    std::snprintf(text, sizeof(text), "az %.0f", options.grid.AzimuthCenter(a));
    cv::putText(sheet, text, cv::Point(x + 2, 28 + label - 4), cv::FONT_HERSHEY_SIMPLEX, 0.4,
                text_color, 1, cv::LINE_AA);
    for (int e = 0; e < rows; ++e) {
      const int y = 28 + label + gap + e * (size + gap);
      const uint8_t* mask =
          grid + options.mask_bytes() * static_cast<size_t>(options.grid.ViewIndex(a, e));
      cv::Mat1b image = UnpackMask(mask, size);
      cv::Mat3b colored;
      cv::cvtColor(image, colored, cv::COLOR_GRAY2BGR);
      colored.copyTo(sheet(cv::Rect(x, y, size, size)));
      if (a == 0) {
        std::snprintf(text, sizeof(text), "el %.0f", options.grid.ElevationCenter(e));
        cv::putText(sheet, text, cv::Point(2, y + size / 2), cv::FONT_HERSHEY_SIMPLEX, 0.4,
                    text_color, 1, cv::LINE_AA);
      }
    }
  }
  return sheet;
}

}  // namespace dmask
