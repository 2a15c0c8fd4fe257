#include "index/retrieval_sheet.h"

#include <cstdio>
#include <opencv2/imgproc.hpp>

#include "renderer/mask.h"

namespace dmask {

cv::Mat3b RetrievalSheet(const std::vector<uint8_t>& query, int query_size,
                         const RetrievalResult& result, const Gallery& gallery,
                         const std::string& right_model_id) {
  const int cell = 128;
  const int label = 36;
  const int count = 1 + static_cast<int>(result.hits.size());
  cv::Mat3b sheet(cell + label, count * (cell + 4) + 4, cv::Vec3b(40, 40, 40));
  auto place = [&](int slot, const cv::Mat1b& mask, const std::string& line1,
                   const std::string& line2, const cv::Scalar* frame) {
    cv::Mat1b scaled;
    cv::resize(mask, scaled, cv::Size(cell, cell), 0, 0, cv::INTER_NEAREST);
    cv::Mat3b colored;
    cv::cvtColor(scaled, colored, cv::COLOR_GRAY2BGR);
    const int x = 4 + slot * (cell + 4);
    colored.copyTo(sheet(cv::Rect(x, 0, cell, cell)));
    if (frame != nullptr) cv::rectangle(sheet, cv::Rect(x, 0, cell, cell), *frame, 2);
    cv::putText(sheet, line1, cv::Point(x, cell + 14), cv::FONT_HERSHEY_SIMPLEX, 0.35,
                cv::Scalar(230, 230, 230), 1, cv::LINE_AA);
    cv::putText(sheet, line2, cv::Point(x, cell + 30), cv::FONT_HERSHEY_SIMPLEX, 0.35,
                cv::Scalar(230, 230, 230), 1, cv::LINE_AA);
  };
  place(0, UnpackMask(query.data(), query_size), "query", "", nullptr);
  const cv::Scalar green(60, 200, 60), red(60, 60, 220);
  // The first gallery entry of each hit's model and bins.
  for (size_t i = 0; i < result.hits.size(); ++i) {
    const RetrievalHit& hit = result.hits[i];
    for (int64_t entry = 0; entry < gallery.size(); ++entry) {
      const GalleryEntry& e = gallery.entries[static_cast<size_t>(entry)];
      if (e.model != hit.model || e.azimuth_bin != hit.azimuth_bin ||
          e.elevation_bin != hit.elevation_bin) {
        continue;
      }
      const int size = gallery.match_size;
      cv::Mat1b mask(size, size);
      for (int y = 0; y < size; ++y) {
        for (int x = 0; x < size; ++x) mask(y, x) = ((gallery.Rows(entry)[y] >> x) & 1) ? 255 : 0;
      }
      char line2[64];
      std::snprintf(line2, sizeof(line2), "az %d el %d  %.3f", hit.azimuth_bin, hit.elevation_bin,
                    hit.score);
      const cv::Scalar* frame = right_model_id.empty()           ? nullptr
                                : hit.model_id == right_model_id ? &green
                                                                 : &red;
      place(static_cast<int>(i) + 1, mask, hit.model_id.substr(0, 20), line2, frame);
      break;
    }
  }
  return sheet;
}

}  // namespace dmask
