// dmask train, eval, pose: the pose model, its evaluation (run by dmask-net,
// cli/pose_runs.cc), and the pose from a mask alone.

#include <cstdio>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "cli/commands.h"
#include "cli/network.h"
#include "cli/retriever.h"
#include "codec/image_io.h"
#include "dataset/view_prior.h"
#include "midlevel/options.h"
#include "pose/mask_pose.h"
#include "util/args.h"
#include "util/file.h"
#include "util/flags.h"
#include "util/parallel.h"
#include "util/progress.h"
#include "util/status.h"

namespace dmask {
namespace {

nlohmann::json MaskPoseJson(const MaskPoseAnswer& answer) {
  nlohmann::json json = {{"cad_id", answer.cad_id},
                         {"instance", answer.instance},
                         {"category", answer.category},
                         {"cad_retrieved", answer.cad_retrieved},
                         {"score", answer.score},
                         {"azimuth_bin", answer.azimuth_bin},
                         {"elevation_bin", answer.elevation_bin},
                         {"azimuth_deg", answer.azimuth_deg},
                         {"elevation_deg", answer.elevation_deg},
                         {"dmask_view", answer.dmask_view}};
  if (answer.refined) {
    json["refined"] = {{"azimuth_deg", answer.refined_pose.angles.azimuth_deg},
                       {"elevation_deg", answer.refined_pose.angles.elevation_deg},
                       {"inplane_deg", answer.refined_pose.angles.inplane_deg},
                       {"distance_radii", answer.refined_pose.distance},
                       {"iou", answer.refined_pose.iou},
                       {"fit", answer.fit},
                       {"renders", answer.refined_pose.renders}};
  }
  if (!answer.ranked.empty()) {
    nlohmann::json ranked = nlohmann::json::array();
    for (const MaskPoseAnswer::Candidate& candidate : answer.ranked) {
      ranked.push_back({{"cad_id", candidate.cad_id},
                        {"instance", candidate.instance},
                        {"iou", candidate.iou},
                        {"fit", candidate.fit}});
    }
    json["ranked"] = ranked;
  }
  return json;
}

std::string MaskPoseText(const MaskPoseAnswer& answer) {
  std::string text = absl::StrFormat(
      "%s (%s, %s, score %.4f): azimuth bin %d (%.0f deg), elevation bin %d (%.0f deg)",
      answer.cad_id, answer.category, answer.cad_retrieved ? "retrieved" : "given", answer.score,
      answer.azimuth_bin, answer.azimuth_deg, answer.elevation_bin, answer.elevation_deg);
  if (answer.refined) {
    absl::StrAppendFormat(
        &text, "; refined azimuth %.1f, elevation %.1f, in-plane %.1f deg (IoU %.3f)",
        answer.refined_pose.angles.azimuth_deg, answer.refined_pose.angles.elevation_deg,
        answer.refined_pose.angles.inplane_deg, answer.refined_pose.iou);
  }
  return text;
}

struct PoseState {
  RetrieverOptions retriever;
  std::string mask, queries, category, cad, view_prior;
  MaskPoseOptions options;  // candidates, prior_weight
  bool refine = false, json = false;
};

void BindPose(Flags* flags, PoseState* state) {
  flags->String("mask", &state->mask, "PNG", "one query (grey >= 128 is the object; any size)")
      .String("queries", &state->queries, "LIST",
              "lines 'PNG [CATEGORY [CAD_ID]]' (tab-separated when a path holds spaces); one "
              "JSON object per line out, in order")
      .String("category", &state->category, "C", "retrieve among this category's models")
      .String("cad", &state->cad, "ID", "this CAD model of the cache, no retrieval")
      .Switch("refine", &state->refine, "also the continuous angles")
      .Int("candidates", &state->options.candidates, 1, MaskPoseOptions::kMaxCandidates,
           "with --refine, the retrieved models refined")
      .String("view-prior", &state->view_prior, "TSV",
              "with --refine, how often each view of a category is photographed (a camera "
              "table: dmask dataset stats --cameras-out): it chooses between poses a mask "
              "cannot tell apart (a symmetric model's ends). Build it from annotations other "
              "than those you judge on")
      .Double("prior-weight", &state->options.prior_weight, 0, 100,
              "the prior's weight against the IoU")
      .Metavar("W");
  BindRetriever(flags, &state->retriever);
  flags->Switch("json", &state->json, "print the result as JSON");
}

absl::Status RunPose(const Args&, PoseState& state) {
  if (state.retriever.cache.empty()) return UsageError("--cache is required");
  if (state.mask.empty() == state.queries.empty()) {
    return UsageError("give either --mask PNG or --queries LIST");
  }
  // Retrieval (and its index) only when a query has no CAD model.
  bool retrieves = !state.mask.empty() && state.cad.empty();
  std::unique_ptr<Retriever> retriever;
  auto open_retrieval = [&]() -> absl::Status {
    if (retrieves) {
      DMASK_ASSIGN_OR_RETURN(retriever, OpenRetriever(state.retriever));
    } else {
      retriever = std::make_unique<Retriever>();
      DMASK_ASSIGN_OR_RETURN(retriever->cache, CacheReader::Open(state.retriever.cache));
      retriever->retrieve = [](const RetrievalRequest&) -> absl::StatusOr<RetrievalResult> {
        return absl::InternalError("no retrieval was opened");
      };
    }
    return absl::OkStatus();
  };
  MaskPoseOptions options = state.options;
  options.threads = state.retriever.jobs;
  ViewPrior prior;
  if (!state.view_prior.empty()) {
    DMASK_ASSIGN_OR_RETURN(prior, ViewPrior::Read(state.view_prior));
  }
  DMASK_ASSIGN_OR_RETURN(const std::unique_ptr<MaskPoseEstimator> estimator,
                         MaskPoseEstimator::Create(options, std::move(prior)));
  const QueryMaskOptions mask_options;

  if (!state.mask.empty()) {
    DMASK_RETURN_IF_ERROR(open_retrieval());
    const CacheReader& cache = *retriever->cache;
    MaskPoseQuery query;
    DMASK_ASSIGN_OR_RETURN(query.mask, ReadMaskImage(state.mask, mask_options));
    query.category = state.category;
    query.cad_id = state.cad;
    query.refine = state.refine;
    absl::StatusOr<std::vector<MaskPoseAnswer>> answers =
        estimator->Estimate({query}, cache, retriever->retrieve);
    if (!answers.ok()) {
      return absl::Status(answers.status().code(),
                          absl::StrCat("'", state.mask, "': ", answers.status().message()));
    }
    if (state.json) {
      nlohmann::json json = MaskPoseJson(answers->front());
      json["query"] = state.mask;
      PrintJson(json);
    } else {
      std::cout << MaskPoseText(answers->front()) << "\n";
    }
    return absl::OkStatus();
  }

  // Batch: lines 'PNG [CATEGORY [CAD_ID]]', tab-separated when the line holds
  // a tab (paths with spaces), else separated by spaces; one JSON object per
  // line out, in input order; a bad line gets an error object and the rest go on.
  std::ifstream list(state.queries);
  if (!list) {
    return absl::NotFoundError(absl::StrCat("cannot read query list '", state.queries, "'"));
  }
  struct Line {
    std::string path;
    MaskPoseQuery query;
    absl::Status status;
    MaskPoseAnswer answer;
  };
  std::vector<Line> lines;
  std::string text;
  while (std::getline(list, text)) {
    const absl::string_view trimmed = absl::StripAsciiWhitespace(text);
    if (trimmed.empty() || trimmed[0] == '#') continue;
    const char separator = trimmed.find('\t') != absl::string_view::npos ? '\t' : ' ';
    const std::vector<std::string> fields =
        absl::StrSplit(trimmed, separator, absl::SkipWhitespace());
    Line line;
    line.path = fields[0];
    if (fields.size() > 3) {
      line.status = absl::InvalidArgumentError("more than 3 fields (PNG [CATEGORY [CAD_ID]])");
    }
    line.query.category = fields.size() > 1 ? fields[1] : state.category;
    line.query.cad_id = fields.size() > 2 ? fields[2] : state.cad;
    line.query.refine = state.refine;
    retrieves = retrieves || line.query.cad_id.empty();
    lines.push_back(std::move(line));
  }
  DMASK_RETURN_IF_ERROR(open_retrieval());
  const CacheReader& cache = *retriever->cache;
  std::optional<ProgressBar> progress(std::in_place, "pose", static_cast<int64_t>(lines.size()));
  ParallelFor(static_cast<int64_t>(lines.size()), options.threads, [&](int64_t index, int) {
    Line& line = lines[static_cast<size_t>(index)];
    if (line.status.ok()) {
      absl::StatusOr<cv::Mat> mask = ReadMaskImage(line.path, mask_options);
      if (mask.ok()) {
        line.query.mask = std::move(mask).value();
        absl::StatusOr<std::vector<MaskPoseAnswer>> answers =
            estimator->Estimate({line.query}, cache, retriever->retrieve);
        if (answers.ok()) {
          line.answer = answers->front();
        } else {
          line.status = answers.status();
        }
      } else {
        line.status = mask.status();
      }
      line.query.mask.release();
    }
    progress->Advance();
  });
  progress.reset();
  int failed = 0;
  for (const Line& line : lines) {
    nlohmann::json json;
    if (line.status.ok()) {
      json = MaskPoseJson(line.answer);
    } else {
      json["error"] = std::string(line.status.message());
      ++failed;
    }
    json["query"] = line.path;
    std::cout << json.dump() << "\n";
  }
  std::cout << std::flush;
  if (failed > 0) {
    return absl::UnknownError(absl::StrCat(failed, " queries failed (see their \"error\")"));
  }
  return absl::OkStatus();
}

// --mirror, and --mirror-features FILE, which implies it: how a stage 1 is told
// to mirror (the rule is CheckMirrorInput's, posenet/options.h).
void BindMirror(Flags* flags, bool* mirror, std::string* mirror_features, const std::string& help) {
  flags
      ->Switch("mirror", mirror,
               absl::StrCat(help,
                            "; a stage 1 on rgb flips its crops, one on features needs "
                            "--mirror-features"))
      .Custom("mirror-features", "FILE",
              "the features of the same images' mirrored crops (dmask features --mirror), the "
              "mirrors of --mirror (which it implies)",
              [mirror, mirror_features](const std::string& file) {
                *mirror_features = file;
                *mirror = true;
                return absl::OkStatus();
              });
}

}  // namespace

void BindTrain(Flags* flags, TrainState* state) {
  Stage1TrainingOptions& stage1 = state->stage1;
  PoseSchedule& schedule = stage1.schedule;
  flags
      ->Custom("stage", "1|2", "the stage to train",
               [state](const std::string& text) {
                 if (text != "1" && text != "2") {
                   return UsageError(absl::StrCat("--stage must be 1 or 2, got '", text, "'"));
                 }
                 state->stage = text == "1" ? 1 : 2;
                 return absl::OkStatus();
               })
      .Required()
      .String("dataset", &stage1.dataset, "DIR", "the dataset (a Pix3D root)")
      .Required()
      .String("features", &stage1.features, "FILE", "its feature file (dmask features)");
  BindMirror(flags, &stage1.mirror, &stage1.mirror_features,
             "stage 1: mirror augmentation, each training sample read half the time as its "
             "mirror, its azimuth mirrored");
  flags->String("out", &stage1.out, "DIR", "the model folder")
      .Required()
      .String("annotations", &stage1.annotations, "FILE",
              "a split file instead of DIR/pix3d.json (the training split)")
      .String("cache", &state->stage2.cache, "FILE",
              "stage 2: the D-mask cache of the dataset (dmask precompute DIR)")
      .Int("candidates", &state->stage2.candidates, Stage2TrainingOptions::kMinCandidates,
           Stage2TrainingOptions::kMaxCandidates, "stage 2: stage 1's top azimuth bins it weighs")
      .Metavar("K")
      .String("variant", &stage1.net.variant, "V",
              "compact (for 2 CPU cores) or paper (the paper's 16 x 63 x 63 -> 512 layer, ~33 M "
              "weights)")
      .Int("channels", &stage1.net.input_channels, 1, PoseNetConfig::kMaxInputChannels,
           absl::StrCat("feature channels (", PoseNetConfig::kRgbChannels, " with --input rgb)"))
      .Metavar("C")
      .Int("mask-side", &stage1.net.mask_side, 0, PoseNetConfig::kMaxMaskSide,
           "stage 1 also reads the object's mask at S x S (16, 32, 64 or 128), its pixels stacked "
           "beside the 16 x 16 features; 0: features alone")
      .Metavar("S")
      .Int("rgb-blocks", &stage1.net.rgb_blocks, 0, OwnEncoderConfig::kMaxBlocks,
           "with --input rgb: dilated residual blocks in its encoder (the shipped normal "
           "encoder has 2)")
      .Metavar("B")
      .String("input", &stage1.net.input, "I",
              absl::StrCat("features, or rgb: stage 1 on the RGB crops (", kRgbInputSize, " x ",
                           kRgbInputSize,
                           ") through an encoder trained with it from scratch, no --features: "
                           "the paper's Baseline"));
  BindGridBins(flags, &stage1.net.grid);
  flags
      ->Double("fraction", &stage1.fraction, 1e-4, 1,
               "train on this seeded share of the training samples (low data)")
      .Metavar("F")
      .Int("epochs", &schedule.epochs, 1, PoseSchedule::kMaxEpochs, "the most epochs")
      .Int("batch", &schedule.batch, PoseSchedule::kMinBatch, PoseSchedule::kMaxBatch,
           "samples per step");
  BindLearningRate(flags, &schedule.learning_rate, "Adam's first learning rate");
  BindSeed(flags, &schedule.seed, "the seed of the validation part, the weights and the shuffles");
  BindJobs(flags, &schedule.threads, "threads");
  flags->Switch("json", &state->json, "print the summary as JSON");
}

void BindEval(Flags* flags, EvalState* state) {
  PoseEvalOptions& options = state->options;
  flags->String("dataset", &options.dataset, "DIR", "the dataset (a Pix3D root)")
      .Required()
      .String("features", &options.features, "FILE", "its feature file (dmask features)")
      .String("annotations", &options.annotations, "FILE",
              "a split file instead of DIR/pix3d.json (the test split)")
      .String("model", &options.model, "DIR", "the model folder")
      .Default("the shipped models/pose")
      .String("cache", &options.cache, "FILE",
              "the D-masks of the dataset's CAD models: adds retrieval and the two-stage sections")
      .String("cad", &options.cad, "C",
              "the CAD model stage 2 sees: retrieved (the index's best model of the sample's "
              "category for its mask) or annotated");
  BindMirror(flags, &options.mirror, &options.mirror_features,
             "test-time mirroring: stage 1 answers the mean over each crop and its mirror");
  flags
      ->String("confusion", &state->confusion, "DIR",
               "confusion matrices as pictures: DIR/SECTION_azimuth.png, ...")
      .Switch("refine", &options.refine,
              "add two_stage_refined: two_stage's answer refined by render and compare with the "
              "CAD model's mesh (its source, as the cache names it, must be readable)");
  BindJobs(flags, &options.threads, "threads");
  flags->Switch("json", &state->json, "print the report as JSON");
}

std::vector<NamedCommand> PoseCommands() {
  return {
      {"train",
       BoundCommand<TrainState>(
           "dmask train --stage 1|2 --dataset DIR --features FILE --out DIR [--cache FILE] "
           "[--json]",
           "Trains a stage of the paper's pose model on a dataset's frozen mid-level features\n"
           "(dmask features; normal + reshading: 16 channels), one model for every category.\n"
           "Stage 1: azimuth and elevation bins by cross-entropy. Stage 2 (after stage 1, into\n"
           "the same DIR): whether a candidate D-mask (stage 1's top azimuth bins at its "
           "elevation\n"
           "bin, from --cache, the D-masks of the dataset's CAD models) shows the pose, by "
           "binary\n"
           "cross-entropy. Adam, step decay (x0.1 every 3 epochs), early stopping on a seeded "
           "10 %\n"
           "validation part (patience 3); keeps the best epoch in DIR/stageN.pt with\n"
           "DIR/stageN.json. Checkpoints every epoch: rerun the same command to resume.\n"
           "Deterministic for a seed and --jobs.\n",
           BindTrain, nullptr)},
      {"eval",
       BoundCommand<EvalState>(
           "dmask eval --dataset DIR --features FILE [--mirror] [--mirror-features FILE] "
           "[--model DIR] [--cache FILE] [--json]",
           "Scores a trained pose model on a dataset (its test split via --annotations): per\n"
           "category azimuth accuracy by the spec's overlap rule, elevation accuracy, top-2, "
           "and\n"
           "the means over categories, as Markdown (or JSON), one section per method: stage1;\n"
           "with --cache (the D-masks of the dataset's CAD models) also retrieval (the view of\n"
           "the best-matching D-mask) and, when DIR holds a stage 2, two_stage (default rule),\n"
           "two_stage_accepted and two_stage_soft. Every section also gives continuous errors\n"
           "(median azimuth and rotation error, share under 30°; bins answer their centres).\n",
           BindEval, nullptr)},
      {"pose",
       BoundCommand<PoseState>(
           "dmask pose --cache FILE (--mask PNG | --queries LIST) [--category C] [--cad ID] "
           "[--refine [--view-prior TSV]] [--exact] [--json]",
           "Pose from an object mask alone (no photograph, no pose model): the CAD model (--cad,\n"
           "or retrieved for the mask as dmask retrieve does), the D-mask view of it that best\n"
           "matches the mask, and with --refine render-and-compare refinement from that view "
           "(and\n"
           "from the best views of three other sides: silhouettes confuse front and back) to\n"
           "continuous azimuth, elevation, in-plane angle and camera distance; a mask cut by the\n"
           "image border is compared with renders cut the same way (the CAD mesh must still be\n"
           "where the cache found it). A retrieved model is refined with the runners-up: the "
           "model\n"
           "that fits best is the answer. For real masks, a cache on a finer grid retrieves "
           "better\n"
           "(docs/pose.md). For poses from a photograph, see dmask serve --model.\n",
           BindPose, RunPose)},
  };
}

}  // namespace dmask
