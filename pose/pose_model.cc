#include "pose/pose_model.h"

#include "absl/strings/str_cat.h"

namespace dmask {

absl::Status PoseModelOptions::Check() const {
  if (threads < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("pose model threads must be >= 1, got ", threads));
  }
  return absl::OkStatus();
}

}  // namespace dmask
