#include "scene/label_sheet.h"

#include <algorithm>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "codec/image_io.h"
#include "util/file.h"
#include "util/status.h"

namespace dmask {
namespace {

using Json = nlohmann::json;
constexpr int kCaptionHeight = 16;

// Edges of a box in LabelCloud's corner order; the first four are the front
// face's (+x: corners 2, 3, 7, 6), drawn thicker.
constexpr int kFrontEdges[4][2] = {{2, 3}, {3, 7}, {7, 6}, {6, 2}};
constexpr int kOtherEdges[8][2] = {{0, 1}, {1, 5}, {5, 4}, {4, 0}, {0, 3}, {1, 2}, {5, 6}, {4, 7}};

absl::StatusOr<cv::Mat3b> Tile(const std::string& root, const Json& record, int width, int height) {
  DMASK_ASSIGN_OR_RETURN(
      cv::Mat photo, ReadImage(root + "/" + record.at("img").get<std::string>(), cv::IMREAD_COLOR));
  DMASK_ASSIGN_OR_RETURN(cv::Mat mask, ReadImage(root + "/" + record.at("mask").get<std::string>(),
                                                 cv::IMREAD_GRAYSCALE));
  cv::Mat3b picture = photo;
  for (int r = 0; r < picture.rows; ++r) {
    for (int c = 0; c < picture.cols; ++c) {
      if (mask.at<uint8_t>(r, c) == 0) continue;
      cv::Vec3b& p = picture(r, c);
      p = cv::Vec3b(static_cast<uint8_t>(p[0] / 2), static_cast<uint8_t>(p[1] / 2 + 100),
                    static_cast<uint8_t>(p[2] / 2 + 60));
    }
  }
  const double scale = std::min(static_cast<double>(width) / picture.cols,
                                static_cast<double>(height) / picture.rows);
  cv::Mat3b tile(height, width, cv::Vec3b(255, 255, 255));
  cv::Mat3b resized;
  cv::resize(picture, resized, cv::Size(), scale, scale, cv::INTER_AREA);
  resized.copyTo(tile(cv::Rect(0, 0, resized.cols, resized.rows)));
  std::vector<cv::Point> corners;
  for (const Json& corner : record.at("corners2d")) {
    corners.emplace_back(static_cast<int>(std::lround(corner[0].get<double>() * scale)),
                         static_cast<int>(std::lround(corner[1].get<double>() * scale)));
  }
  if (corners.size() == 8) {
    for (const auto& edge : kOtherEdges) {
      cv::line(tile, corners[edge[0]], corners[edge[1]], {40, 220, 255}, 1, cv::LINE_AA);
    }
    for (const auto& edge : kFrontEdges) {
      cv::line(tile, corners[edge[0]], corners[edge[1]], {40, 40, 255}, 2, cv::LINE_AA);
    }
  }
  return tile;
}

}  // namespace

absl::StatusOr<cv::Mat3b> LabelContactSheet(const std::string& root, int count, int columns,
                                            int tile) {
  DMASK_ASSIGN_OR_RETURN(const std::string text, ReadFile(root + "/pix3d.json"));
  const Json records = Json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (!records.is_array() || records.empty()) {
    return absl::InvalidArgumentError(root + "/pix3d.json holds no records");
  }
  count = std::min<int>(count, static_cast<int>(records.size()));
  columns = std::max(1, std::min(columns, count));
  const int rows = (count + columns - 1) / columns;
  const int tile_height = tile * 3 / 4;
  cv::Mat3b sheet(rows * (tile_height + kCaptionHeight), columns * tile, cv::Vec3b(255, 255, 255));
  for (int k = 0; k < count; ++k) {
    const Json& record = records[static_cast<size_t>(k) * records.size() / count];
    cv::Mat3b picture;
    try {
      DMASK_ASSIGN_OR_RETURN(picture, Tile(root, record, tile, tile_height));
    } catch (const Json::exception&) {
      return absl::InvalidArgumentError(
          absl::StrCat(root, "/pix3d.json: record ", k, " lacks img, mask or corners2d"));
    }
    const int x = (k % columns) * tile, y = (k / columns) * (tile_height + kCaptionHeight);
    picture.copyTo(sheet(cv::Rect(x, y, tile, tile_height)));
    const std::string caption =
        absl::StrFormat("%s az %.0f el %.0f vis %.0f%%", record.value("category", "?"),
                        record.value("azimuth", 0.0), record.value("elevation", 0.0),
                        100 * record.value("visible_fraction", 1.0));
    cv::putText(sheet, caption, {x + 3, y + tile_height + 12}, cv::FONT_HERSHEY_SIMPLEX, 0.36,
                {0, 0, 0}, 1, cv::LINE_AA);
  }
  return sheet;
}

}  // namespace dmask
