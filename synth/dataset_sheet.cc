#include "synth/dataset_sheet.h"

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

cv::Mat3b Tile(const cv::Mat& image, int tile) {
  cv::Mat3b colour;
  if (image.channels() == 1) {
    cv::cvtColor(image, colour, cv::COLOR_GRAY2BGR);
  } else {
    colour = image;
  }
  // Fit, keeping the aspect ratio, on grey.
  const double scale = static_cast<double>(tile) / std::max(colour.cols, colour.rows);
  cv::Mat3b fitted;
  cv::resize(colour, fitted, cv::Size(), scale, scale, cv::INTER_AREA);
  cv::Mat3b out(tile, tile, cv::Vec3b(235, 235, 235));
  const cv::Rect area((tile - fitted.cols) / 2, (tile - fitted.rows) / 2,
                      std::min(tile, fitted.cols), std::min(tile, fitted.rows));
  fitted(cv::Rect(0, 0, area.width, area.height)).copyTo(out(area));
  return out;
}

}  // namespace

absl::StatusOr<cv::Mat3b> DatasetContactSheet(const std::string& root, int count, int tile) {
  DMASK_ASSIGN_OR_RETURN(const std::string text, ReadFile(root + "/pix3d.json"));
  const nlohmann::json records = nlohmann::json::parse(text, nullptr, false);
  if (records.is_discarded() || !records.is_array() || records.empty()) {
    return absl::InvalidArgumentError(root + "/pix3d.json is not a non-empty annotation list");
  }
  count = std::max(1, std::min<int>(count, static_cast<int>(records.size())));
  const char* titles[] = {
      "photo", "visible, amodal outline", "predicted mask", "normals", "re-shading", "depth"};
  constexpr int kColumns = 6, kHeader = 22, kCaption = 18;
  cv::Mat3b sheet(kHeader + count * (tile + kCaption), kColumns * tile, cv::Vec3b(255, 255, 255));
  for (int c = 0; c < kColumns; ++c) {
    cv::putText(sheet, titles[c], {c * tile + 4, 15}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 0}, 1,
                cv::LINE_AA);
  }
  for (int row = 0; row < count; ++row) {
    const nlohmann::json& record =
        records[static_cast<size_t>(row) * records.size() / static_cast<size_t>(count)];
    auto read = [&](const char* field, int flags) -> absl::StatusOr<cv::Mat> {
      if (!record.contains(field) || !record[field].is_string()) {
        return absl::InvalidArgumentError(absl::StrCat("a record lacks '", field, "'"));
      }
      return ReadImage(root + "/" + record[field].get<std::string>(), flags);
    };
    DMASK_ASSIGN_OR_RETURN(cv::Mat photo, read("img", cv::IMREAD_COLOR));
    DMASK_ASSIGN_OR_RETURN(cv::Mat visible, read("mask", cv::IMREAD_GRAYSCALE));
    DMASK_ASSIGN_OR_RETURN(cv::Mat amodal, read("amodal_mask", cv::IMREAD_GRAYSCALE));
    DMASK_ASSIGN_OR_RETURN(cv::Mat predicted, read("predicted_mask", cv::IMREAD_GRAYSCALE));
    DMASK_ASSIGN_OR_RETURN(cv::Mat normals, read("normal", cv::IMREAD_COLOR));
    DMASK_ASSIGN_OR_RETURN(cv::Mat reshading, read("reshading", cv::IMREAD_GRAYSCALE));
    DMASK_ASSIGN_OR_RETURN(cv::Mat depth, read("depth", cv::IMREAD_UNCHANGED));
    cv::Mat3b masks = cv::Mat3b(photo.size(), cv::Vec3b(40, 40, 40));
    masks.setTo(cv::Vec3b(90, 200, 90), visible);
    std::vector<std::vector<cv::Point>> outline;
    cv::findContours(amodal, outline, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE);
    cv::drawContours(masks, outline, -1, cv::Scalar(60, 60, 230), 2);
    cv::Mat depth_8, depth_colour;
    double high = 1;
    cv::minMaxLoc(depth, nullptr, &high);
    depth.convertTo(depth_8, CV_8U, 255.0 / std::max(1.0, high));
    cv::applyColorMap(depth_8, depth_colour, cv::COLORMAP_VIRIDIS);
    const cv::Mat tiles[] = {photo, masks, predicted, normals, reshading, depth_colour};
    const int y = kHeader + row * (tile + kCaption);
    for (int c = 0; c < kColumns; ++c)
      Tile(tiles[c], tile).copyTo(sheet(cv::Rect(c * tile, y, tile, tile)));
    const std::string caption = absl::StrFormat(
        "%s  azimuth %.0f  elevation %.0f  in-plane %.0f  visible %.0f%%  predicted: %s  [%s]",
        record.value("category", "?"), record.value("azimuth", 0.0), record.value("elevation", 0.0),
        record.value("inplane", 0.0), 100 * record.value("visible_fraction", 0.0),
        record.value("predicted_mask_level", "?"), record.value("source_model", "?"));
    cv::putText(sheet, caption, {4, y + tile + 13}, cv::FONT_HERSHEY_SIMPLEX, 0.38, {0, 0, 0}, 1,
                cv::LINE_AA);
  }
  return sheet;
}

}  // namespace dmask
