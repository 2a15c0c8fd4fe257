#include "posenet/evaluate.h"

#include <algorithm>
#include <chrono>
#include <memory>
#include <numeric>
#include <optional>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "cache/cache.h"
#include "cache/model_meshes.h"
#include "index/mask_index.h"
#include "index/query_mask.h"
#include "posenet/stage2.h"
#include "util/file.h"
#include "util/parallel.h"
#include "util/status.h"

namespace dmask {
namespace {

std::vector<std::vector<int64_t>> Confusion(const torch::Tensor& truth, const torch::Tensor& answer,
                                            int bins) {
  std::vector<std::vector<int64_t>> counts(static_cast<size_t>(bins),
                                           std::vector<int64_t>(static_cast<size_t>(bins), 0));
  const torch::Tensor t = truth.contiguous(), a = answer.reshape({-1}).contiguous();
  for (int64_t i = 0; i < t.size(0); ++i) {
    ++counts[static_cast<size_t>(t.data_ptr<int64_t>()[i])]
            [static_cast<size_t>(a.data_ptr<int64_t>()[i])];
  }
  return counts;
}

double Median(std::vector<double> values) {
  if (values.empty()) return 0;
  const size_t middle = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + static_cast<ptrdiff_t>(middle), values.end());
  if (values.size() % 2 == 1) return values[middle];
  const double upper = values[middle];
  return 0.5 * (upper +
                *std::max_element(values.begin(), values.begin() + static_cast<ptrdiff_t>(middle)));
}

ContinuousAccuracy Continuous(const std::vector<double>& azimuth_errors,
                              const std::vector<double>& rotation_errors) {
  ContinuousAccuracy accuracy;
  accuracy.samples = static_cast<int64_t>(rotation_errors.size());
  accuracy.median_azimuth_error = Median(azimuth_errors);
  accuracy.median_rotation_error = Median(rotation_errors);
  const auto within = std::count_if(rotation_errors.begin(), rotation_errors.end(),
                                    [](double error) { return error < 30.0; });
  accuracy.accuracy_30 =
      rotation_errors.empty() ? 0 : static_cast<double>(within) / rotation_errors.size();
  return accuracy;
}

ContinuousReport ScoreContinuous(const std::vector<ViewAngles>& answers,
                                 const PoseSamples& samples) {
  std::map<std::string, std::pair<std::vector<double>, std::vector<double>>> by_category;
  std::vector<double> azimuth_errors, rotation_errors;
  for (size_t i = 0; i < answers.size(); ++i) {
    const double azimuth = AzimuthDistance(answers[i].azimuth_deg, samples.angles[i].azimuth_deg);
    const double rotation = RotationErrorDegrees(answers[i], samples.angles[i]);
    auto& [category_azimuth, category_rotation] = by_category[samples.categories[i]];
    category_azimuth.push_back(azimuth);
    category_rotation.push_back(rotation);
    azimuth_errors.push_back(azimuth);
    rotation_errors.push_back(rotation);
  }
  ContinuousReport report;
  report.all = Continuous(azimuth_errors, rotation_errors);
  for (const auto& [category, errors] : by_category) {
    report.per_category[category] = Continuous(errors.first, errors.second);
  }
  return report;
}

// A section for answers in bins; `angles` are their continuous answers
// (default: the bins' centres with no in-plane turn).
PoseEvalSection Section(const std::string& name, const torch::Tensor& azimuth,
                        const torch::Tensor& elevation, const PoseSamples& samples,
                        std::vector<ViewAngles> angles = {}) {
  PoseEvalSection section;
  section.name = name;
  section.top1 = ScorePoseBins(azimuth, elevation, samples);
  section.azimuth_confusion = Confusion(samples.azimuth, azimuth, samples.grid.azimuth_bins);
  section.elevation_confusion =
      Confusion(samples.elevation, elevation, samples.grid.elevation_bins);
  if (angles.empty()) {
    const torch::Tensor a = azimuth.reshape({-1}).contiguous(),
                        e = elevation.reshape({-1}).contiguous();
    for (int64_t i = 0; i < a.size(0); ++i) {
      angles.push_back({samples.grid.AzimuthCenter(static_cast<int>(a.data_ptr<int64_t>()[i])),
                        samples.grid.ElevationCenter(static_cast<int>(e.data_ptr<int64_t>()[i])),
                        0.0});
    }
  }
  section.continuous = ScoreContinuous(angles, samples);
  return section;
}

// two_stage's answers refined against the meshes of `models` (cache ids).
absl::StatusOr<PoseEvalSection> RefinedSection(const PoseEvalOptions& options,
                                               const CacheReader& cache,
                                               const std::vector<std::string>& models,
                                               const torch::Tensor& azimuth,
                                               const torch::Tensor& elevation,
                                               const PoseSamples& samples, int threads,
                                               PoseEvaluation* evaluation) {
  DMASK_RETURN_IF_ERROR(options.refine_options.Check());
  ModelMeshes meshes(64);
  std::vector<std::unique_ptr<PoseRefiner>> refiners;
  refiners.reserve(static_cast<size_t>(threads));
  for (int t = 0; t < threads; ++t) {
    refiners.push_back(std::make_unique<PoseRefiner>(options.refine_options));
  }
  QueryMaskOptions query;
  query.mask_size = options.refine_options.mask_size;
  std::vector<ViewAngles> angles(static_cast<size_t>(samples.size()));
  std::vector<absl::Status> errors(angles.size());
  std::vector<int> renders(angles.size(), 0);
  const torch::Tensor a = azimuth.contiguous(), e = elevation.contiguous();
  const auto start = std::chrono::steady_clock::now();
  ParallelFor(samples.size(), threads, [&](int64_t i, int worker) {
    const size_t s = static_cast<size_t>(i);
    const absl::Status status = [&]() -> absl::Status {
      const std::optional<int64_t> record = cache.Find(models[s]);
      if (!record) return absl::NotFoundError(absl::StrCat("no CAD model '", models[s], "'"));
      DMASK_ASSIGN_OR_RETURN(const auto mesh, meshes.Get(cache.model(*record)));
      DMASK_ASSIGN_OR_RETURN(const std::vector<uint8_t> mask,
                             ReadAndNormalizeMask(samples.mask_paths[s], query));
      const RefinedPose refined = refiners[static_cast<size_t>(worker)]->Refine(
          *mesh, mask.data(),
          samples.grid.AzimuthCenter(static_cast<int>(a.data_ptr<int64_t>()[i])),
          samples.grid.ElevationCenter(static_cast<int>(e.data_ptr<int64_t>()[i])));
      angles[s] = refined.angles;
      renders[s] = refined.renders;
      return absl::OkStatus();
    }();
    if (!status.ok()) {
      errors[s] =
          absl::Status(status.code(), absl::StrCat(samples.images[s], ": ", status.message()));
    }
  });
  for (const absl::Status& error : errors) DMASK_RETURN_IF_ERROR(error);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  evaluation->refine_seconds = seconds * threads / static_cast<double>(samples.size());
  evaluation->refine_renders =
      std::accumulate(renders.begin(), renders.end(), 0.0) / static_cast<double>(samples.size());
  torch::Tensor refined_azimuth = torch::empty({samples.size()}, torch::kLong);
  torch::Tensor refined_elevation = torch::empty({samples.size()}, torch::kLong);
  for (size_t s = 0; s < angles.size(); ++s) {
    refined_azimuth[static_cast<int64_t>(s)] = samples.grid.AzimuthBin(angles[s].azimuth_deg);
    refined_elevation[static_cast<int64_t>(s)] = samples.grid.ElevationBin(angles[s].elevation_deg);
  }
  return Section("two_stage_refined", refined_azimuth, refined_elevation, samples,
                 std::move(angles));
}

struct Retrieved {
  std::vector<std::string> models;
  torch::Tensor azimuth, elevation;  // N long: the best D-mask's bins
};

// The best D-mask of the sample's category for every sample's mask.
absl::StatusOr<Retrieved> RetrieveAll(const CacheReader& cache, const PoseSamples& samples,
                                      int threads) {
  MaskIndexOptions options;
  std::unique_ptr<MaskIndex> index;
  const std::string index_path = DefaultIndexPath(cache.path());
  if (FileExists(index_path)) {
    DMASK_ASSIGN_OR_RETURN(index, MaskIndex::LoadForCache(index_path, cache, options));
  } else {
    DMASK_ASSIGN_OR_RETURN(Gallery gallery,
                           GalleryFromCache(cache, options.matching.match_size, threads));
    DMASK_ASSIGN_OR_RETURN(index, MaskIndex::Create(std::move(gallery), options, threads));
  }
  QueryMaskOptions query;
  query.mask_size = cache.options().mask_size;
  Retrieved out;
  out.models.resize(static_cast<size_t>(samples.size()));
  out.azimuth = torch::zeros({samples.size()}, torch::kLong);
  out.elevation = torch::zeros({samples.size()}, torch::kLong);
  std::vector<absl::Status> errors(static_cast<size_t>(samples.size()));
  ParallelFor(samples.size(), threads, [&](int64_t i, int) {
    const size_t s = static_cast<size_t>(i);
    const auto result = [&]() -> absl::StatusOr<RetrievalHit> {
      DMASK_ASSIGN_OR_RETURN(const std::vector<uint8_t> mask,
                             ReadAndNormalizeMask(samples.mask_paths[s], query));
      RetrievalRequest request;
      request.packed_query = mask.data();
      request.mask_size = query.mask_size;
      request.category = samples.categories[s];
      request.top_k = 1;
      DMASK_ASSIGN_OR_RETURN(const RetrievalResult found, index->Retrieve(request));
      if (found.hits.empty()) return absl::NotFoundError("no D-mask matches");
      return found.hits.front();
    }();
    if (!result.ok()) {
      errors[s] = absl::Status(result.status().code(),
                               absl::StrCat(samples.images[s], ": ", result.status().message()));
      return;
    }
    out.models[s] = result->model_id;
    out.azimuth[i] = result->azimuth_bin;
    out.elevation[i] = result->elevation_bin;
  });
  for (const absl::Status& error : errors) DMASK_RETURN_IF_ERROR(error);
  return out;
}

nlohmann::json ContinuousJson(const ContinuousAccuracy& accuracy) {
  return {{"samples", accuracy.samples},
          {"median_azimuth_error", accuracy.median_azimuth_error},
          {"median_rotation_error", accuracy.median_rotation_error},
          {"accuracy_30", accuracy.accuracy_30}};
}

nlohmann::json ConfusionJson(const std::vector<std::vector<int64_t>>& counts) {
  nlohmann::json json = nlohmann::json::array();
  for (const auto& row : counts) json.push_back(row);
  return json;
}

}  // namespace

absl::StatusOr<PoseEvaluation> EvaluatePose(const PoseEvalOptions& options) {
  DMASK_RETURN_IF_ERROR(options.Check());
  const int threads = options.threads > 0 ? options.threads : HardwareThreads();
  torch::set_num_threads(threads);
  PoseNetConfig config;
  DMASK_ASSIGN_OR_RETURN(Stage1Net stage1, LoadStage1(options.model, &config));
  PoseEvaluation evaluation;
  evaluation.grid = config.grid;
  if (config.input == "features" && options.features.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat("eval needs --features FILE: ", options.model, " reads mid-level features"));
  }
  DMASK_RETURN_IF_ERROR(CheckMirrorInput(config.input, options.mirror, options.mirror_features));
  DMASK_ASSIGN_OR_RETURN(
      PoseSamples samples,
      LoadStage1Samples(config, options.dataset, options.annotations, options.features, threads));
  DMASK_ASSIGN_OR_RETURN(Stage1Predictions predictions, PredictStage1(stage1, samples));
  if (options.mirror) {
    DMASK_ASSIGN_OR_RETURN(const PoseSamples mirrored,
                           MirroredStage1Samples(config, samples, options.dataset,
                                                 options.annotations, options.mirror_features));
    DMASK_ASSIGN_OR_RETURN(const Stage1Predictions of_mirror, PredictStage1(stage1, mirrored));
    predictions = AverageMirrored(predictions, of_mirror);
    evaluation.mirrored = true;
  }
  PoseEvalSection first =
      Section("stage1", predictions.azimuth.argmax(1), predictions.elevation.argmax(1), samples);
  first.top2 = ScoreStage1(predictions, samples, 2);
  first.has_top2 = true;
  evaluation.sections.push_back(std::move(first));
  if (options.cache.empty()) return evaluation;

  DMASK_ASSIGN_OR_RETURN(const auto cache, CacheReader::Open(options.cache));
  if (cache->options().grid.azimuth_bins != config.grid.azimuth_bins ||
      cache->options().grid.elevation_bins != config.grid.elevation_bins) {
    return absl::InvalidArgumentError(
        absl::StrCat(options.cache, " holds a ", cache->options().grid.azimuth_bins, "×",
                     cache->options().grid.elevation_bins, " grid; the model has ",
                     config.grid.azimuth_bins, "×", config.grid.elevation_bins, " bins"));
  }
  const bool two_stage = FileExists(options.model + "/stage2.json");
  int candidates = 0;
  Stage2Net stage2{nullptr};
  if (two_stage) {
    DMASK_ASSIGN_OR_RETURN(stage2, LoadStage2(options.model, &candidates));
  }
  const int side = two_stage ? Stage2Side(stage2->config) : 32;
  DMASK_RETURN_IF_ERROR(
      LoadSampleMasks(options.dataset, options.annotations, side, threads, &samples));
  DMASK_ASSIGN_OR_RETURN(const Retrieved retrieved, RetrieveAll(*cache, samples, threads));
  evaluation.sections.push_back(
      Section("retrieval", retrieved.azimuth, retrieved.elevation, samples));
  int64_t agree = 0;
  for (int64_t i = 0; i < samples.size(); ++i) {
    agree += retrieved.models[static_cast<size_t>(i)] == samples.models[static_cast<size_t>(i)];
  }
  evaluation.cad_agreement = static_cast<double>(agree) / static_cast<double>(samples.size());
  if (!two_stage) return evaluation;

  evaluation.cad = options.cad;
  evaluation.default_rule = CandidateRuleName(kDefaultCandidateRule);
  const std::vector<std::string>& models =
      options.cad == "retrieved" ? retrieved.models : samples.models;
  DMASK_ASSIGN_OR_RETURN(const DMaskBank bank,
                         DMaskBank::Create(*cache, models, side, samples.crop_margin, threads));
  DMASK_ASSIGN_OR_RETURN(const torch::Tensor rows, bank.Rows(models));
  DMASK_ASSIGN_OR_RETURN(const TwoStagePredictions chosen,
                         PredictTwoStage(stage2, predictions, samples, bank, rows, candidates));
  evaluation.sections.insert(
      evaluation.sections.begin() + 1,
      {Section("two_stage", chosen.Choose(kDefaultCandidateRule), chosen.elevation, samples),
       Section("two_stage_accepted", chosen.Choose(CandidateRule::kAccepted), chosen.elevation,
               samples),
       Section("two_stage_soft", chosen.Choose(CandidateRule::kSoft), chosen.elevation, samples)});
  if (options.refine) {
    DMASK_ASSIGN_OR_RETURN(
        PoseEvalSection refined,
        RefinedSection(options, *cache, models, chosen.Choose(kDefaultCandidateRule),
                       chosen.elevation, samples, threads, &evaluation));
    evaluation.sections.insert(evaluation.sections.begin() + 2, std::move(refined));
  }
  return evaluation;
}

nlohmann::json PoseEvaluationToJson(const PoseEvaluation& evaluation) {
  nlohmann::json json = {{"azimuth_bins", evaluation.grid.azimuth_bins},
                         {"elevation_bins", evaluation.grid.elevation_bins},
                         {"azimuth_overlap_degrees", evaluation.grid.AzimuthOverlap()},
                         {"mirrored", evaluation.mirrored}};
  if (!evaluation.cad.empty()) {
    json["cad"] = evaluation.cad;
    json["two_stage_rule"] = evaluation.default_rule;
  }
  if (evaluation.cad_agreement >= 0) json["retrieved_cad_agreement"] = evaluation.cad_agreement;
  if (evaluation.refine_renders > 0) {
    json["refine"] = {{"seconds_per_sample", evaluation.refine_seconds},
                      {"renders_per_sample", evaluation.refine_renders}};
  }
  for (const PoseEvalSection& section : evaluation.sections) {
    nlohmann::json entry = PoseAccuracyToJson(section.top1);
    if (section.has_top2) entry["top2"] = PoseAccuracyToJson(section.top2);
    entry["azimuth_confusion"] = ConfusionJson(section.azimuth_confusion);
    entry["elevation_confusion"] = ConfusionJson(section.elevation_confusion);
    nlohmann::json continuous = ContinuousJson(section.continuous.all);
    for (const auto& [category, accuracy] : section.continuous.per_category) {
      continuous["per_category"][category] = ContinuousJson(accuracy);
    }
    entry["continuous"] = continuous;
    json[section.name] = entry;
  }
  return json;
}

std::string PoseEvaluationToMarkdown(const PoseEvaluation& evaluation) {
  const GridSpec& grid = evaluation.grid;
  std::string text;
  for (const PoseEvalSection& section : evaluation.sections) {
    absl::StrAppendFormat(&text, "## %s (%d azimuth bins, ±%.2f° overlap; %d elevation bins)\n\n",
                          section.name, grid.azimuth_bins, grid.AzimuthOverlap(),
                          grid.elevation_bins);
    absl::StrAppend(&text, "| category | samples | azimuth | elevation |",
                    section.has_top2 ? " azimuth top-2 |" : "",
                    " median azimuth error | median rotation error | rotation < 30° |",
                    "\n|---|---|---|---|", section.has_top2 ? "---|" : "", "---|---|---|\n");
    auto append_continuous = [&text](const ContinuousAccuracy& accuracy) {
      absl::StrAppendFormat(&text, " %.1f° | %.1f° | %.2f |\n", accuracy.median_azimuth_error,
                            accuracy.median_rotation_error, 100 * accuracy.accuracy_30);
    };
    for (const auto& [category, accuracy] : section.top1.per_category) {
      absl::StrAppendFormat(&text, "| %s | %d | %.2f | %.2f |", category, accuracy.samples,
                            100 * accuracy.azimuth, 100 * accuracy.elevation);
      if (section.has_top2) {
        absl::StrAppendFormat(&text, " %.2f |",
                              100 * section.top2.per_category.at(category).azimuth);
      }
      append_continuous(section.continuous.per_category.at(category));
    }
    absl::StrAppendFormat(&text, "| **mean** | %d | %.2f | %.2f |", section.top1.all.samples,
                          100 * section.top1.mean_azimuth, 100 * section.top1.mean_elevation);
    if (section.has_top2) absl::StrAppendFormat(&text, " %.2f |", 100 * section.top2.mean_azimuth);
    append_continuous(section.continuous.all);
    text += "\n";
  }
  if (evaluation.mirrored) {
    text += "stage1: the mean over each crop and its mirror (test-time mirroring).\n";
  }
  if (!evaluation.cad.empty()) {
    absl::StrAppend(&text, "two_stage: the ", evaluation.default_rule, " rule; stage 2 saw the ",
                    evaluation.cad, " CAD model.\n");
  }
  absl::StrAppend(&text,
                  "Continuous errors are medians (and the share under 30°) over the samples; the "
                  "mean row's over all samples.\n");
  if (evaluation.refine_renders > 0) {
    absl::StrAppendFormat(&text, "Refinement: %.0f silhouettes, %.1f ms per sample.\n",
                          evaluation.refine_renders, 1000 * evaluation.refine_seconds);
  }
  if (evaluation.cad_agreement >= 0) {
    absl::StrAppendFormat(&text, "The retrieved CAD model is the annotated one for %.1f %%.\n",
                          100 * evaluation.cad_agreement);
  }
  return text;
}

}  // namespace dmask
