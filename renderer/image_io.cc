#include "renderer/image_io.h"

#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"
#include "util/file.h"
#include "util/status.h"

namespace dmask {

absl::Status WriteImage(const std::string& path, const cv::Mat& image,
                        const std::vector<int>& params) {
  bool written = false;
  try {
    written = cv::imwrite(path, image, params);
  } catch (const cv::Exception& error) {
    return absl::InternalError(absl::StrCat("cannot write '", path, "': ", error.what()));
  }
  if (!written) return absl::InternalError(absl::StrCat("cannot write '", path, "'"));
  return absl::OkStatus();
}

absl::StatusOr<cv::Mat> ReadImage(const std::string& path, int flags) {
  DMASK_ASSIGN_OR_RETURN(const std::string bytes, ReadFile(path, size_t{1} << 30));
  cv::Mat image;
  try {
    image = cv::imdecode(
        cv::Mat(1, static_cast<int>(bytes.size()), CV_8U, const_cast<char*>(bytes.data())), flags);
  } catch (const cv::Exception& error) {
    return absl::InvalidArgumentError(absl::StrCat("cannot decode '", path, "': ", error.what()));
  }
  if (image.empty()) return absl::InvalidArgumentError(absl::StrCat("cannot decode '", path, "'"));
  return image;
}

}  // namespace dmask
