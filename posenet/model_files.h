#pragma once

// What a pose model folder's JSON files are, as both the loaders (stage1.h,
// stage2.h) and the training (training.h) read and write them: their kinds
// and version, the network config's fields. Internal to posenet/.

#include <nlohmann/json.hpp>
#include <string>

#include "absl/status/statusor.h"
#include "posenet/options.h"

namespace dmask {
namespace internal {

inline constexpr char kStage1Kind[] = "dmask-pose-stage1";
inline constexpr char kStage2Kind[] = "dmask-pose-stage2";
inline constexpr int kModelVersion = 1;  // of both stages' files

// stage1.json's "net": the network's config.
nlohmann::json NetJson(const PoseNetConfig& net);
// The config `json` (NetJson's) names; unchecked.
PoseNetConfig NetFromJson(const nlohmann::json& json);

// The hash of MODEL_DIR/stage1.pt, which stage2.json names: a stage 2 is
// refused beside another stage 1 than it was trained on.
absl::StatusOr<std::string> Stage1Hash(const std::string& model_dir);

// Reads a JSON object file (model configs, checkpoints).
absl::StatusOr<nlohmann::json> ReadJsonObject(const std::string& path);

}  // namespace internal
}  // namespace dmask
