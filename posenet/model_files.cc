#include "posenet/model_files.h"

#include "absl/strings/str_cat.h"
#include "util/file.h"
#include "util/hash.h"
#include "util/status.h"

namespace dmask {
namespace internal {

nlohmann::json NetJson(const PoseNetConfig& net) {
  nlohmann::json json = {{"variant", net.variant},
                         {"input", net.input},
                         {"input_channels", net.input_channels},
                         {"azimuth_bins", net.grid.azimuth_bins},
                         {"elevation_bins", net.grid.elevation_bins},
                         {"dropout", net.dropout}};
  // Written only when used, so that the runs and models from before it
  // existed keep their JSON (and their checkpoints resume).
  if (net.mask_side != 0) json["mask_side"] = net.mask_side;
  if (net.rgb_blocks != 0) json["rgb_blocks"] = net.rgb_blocks;
  return json;
}

PoseNetConfig NetFromJson(const nlohmann::json& json) {
  PoseNetConfig config;
  config.variant = json.value("variant", "");
  config.input = json.value("input", "features");
  config.input_channels = json.value("input_channels", 0);
  config.grid.azimuth_bins = json.value("azimuth_bins", 0);
  config.grid.elevation_bins = json.value("elevation_bins", 0);
  config.dropout = json.value("dropout", 0.0);
  config.mask_side = json.value("mask_side", 0);
  config.rgb_blocks = json.value("rgb_blocks", 0);
  return config;
}

absl::StatusOr<std::string> Stage1Hash(const std::string& model_dir) {
  DMASK_ASSIGN_OR_RETURN(const Hash128 hash, HashFile(model_dir + "/stage1.pt"));
  return hash.ToHex();
}

absl::StatusOr<nlohmann::json> ReadJsonObject(const std::string& path) {
  DMASK_ASSIGN_OR_RETURN(const std::string text, ReadFile(path, 1 << 24));
  nlohmann::json json = nlohmann::json::parse(text, nullptr, false);
  if (json.is_discarded() || !json.is_object()) {
    return absl::DataLossError(absl::StrCat(path, " is not a JSON object"));
  }
  return json;
}

}  // namespace internal
}  // namespace dmask
