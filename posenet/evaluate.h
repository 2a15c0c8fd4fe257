#pragma once

// `dmask eval`: the paper's pose tables for one model folder on one dataset,
// one section per method, each with per-category and mean accuracies:
//   stage1              stage 1's top bins;
//   two_stage           stage 2 over stage 1's candidates by the default rule,
//   two_stage_accepted  ... by the paper's rule (Ŷ·P),
//   two_stage_soft      ... by σ·P;
//   retrieval           the bins of the best-matching D-mask of the retrieval
//                       index (the query mask against its category's models);
//   two_stage_refined   with `refine`: two_stage's answer refined by render
//                       and compare (pose/refine.h) against the CAD model's mesh.
// Every section also has the continuous errors of Pose-from-Shape (bins
// answer their centres, with no in-plane turn): median azimuth and rotation
// errors and the share of rotation errors under 30°.
// The two-stage sections need a stage 2 in the folder and the D-mask cache of
// the dataset's CAD models; stage 2 shows it the CAD model the retrieval
// index finds for the sample's mask in its category (`cad` = "retrieved", as
// at test time) or the annotated one ("annotated").

#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "posenet/accuracy.h"
#include "posenet/options.h"

namespace dmask {

// Errors of continuous answers, in degrees.
struct ContinuousAccuracy {
  int64_t samples = 0;
  double median_azimuth_error = 0;
  double median_rotation_error = 0;
  double accuracy_30 = 0;  // share of rotation errors below 30°
};
struct ContinuousReport {
  std::map<std::string, ContinuousAccuracy> per_category;
  ContinuousAccuracy all;
};

struct PoseEvalSection {
  std::string name;  // "stage1", "two_stage", ...
  PoseAccuracyReport top1;
  PoseAccuracyReport top2;  // stage 1 only: either of its two most probable bins
  bool has_top2 = false;
  ContinuousReport continuous;
  // Counts by true (row) and answered (column) bin.
  std::vector<std::vector<int64_t>> azimuth_confusion, elevation_confusion;
};

struct PoseEvaluation {
  GridSpec grid;
  std::string cad;            // what stage 2 saw; empty without stage 2
  std::string default_rule;   // which rule "two_stage" is
  double cad_agreement = -1;  // share of retrieved CAD models that are the annotated one
  bool mirrored = false;      // stage 1 averaged over each crop and its mirror
  double refine_seconds = 0;  // per sample, when refined
  double refine_renders = 0;  // silhouettes per sample, when refined
  std::vector<PoseEvalSection> sections;
};

absl::StatusOr<PoseEvaluation> EvaluatePose(const PoseEvalOptions& options);

nlohmann::json PoseEvaluationToJson(const PoseEvaluation& evaluation);
std::string PoseEvaluationToMarkdown(const PoseEvaluation& evaluation);

}  // namespace dmask
