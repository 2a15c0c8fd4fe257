#include "pose/evaluate.h"

#include <memory>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "cache/cache.h"
#include "index/mask_index.h"
#include "index/query_mask.h"
#include "pose/stage2.h"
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

PoseEvalSection Section(const std::string& name, const torch::Tensor& azimuth,
                        const torch::Tensor& elevation, const PoseSamples& samples) {
  PoseEvalSection section;
  section.name = name;
  section.top1 = ScorePoseBins(azimuth, elevation, samples);
  section.azimuth_confusion = Confusion(samples.azimuth, azimuth, samples.grid.azimuth_bins);
  section.elevation_confusion =
      Confusion(samples.elevation, elevation, samples.grid.elevation_bins);
  return section;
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

nlohmann::json ConfusionJson(const std::vector<std::vector<int64_t>>& counts) {
  nlohmann::json json = nlohmann::json::array();
  for (const auto& row : counts) json.push_back(row);
  return json;
}

}  // namespace

absl::Status PoseEvalOptions::Check() const {
  for (const auto& [value, flag] :
       {std::pair{&dataset, "--dataset DIR"}, {&model, "--model DIR"}}) {
    if (value->empty()) return absl::InvalidArgumentError(absl::StrCat("eval needs ", flag));
  }
  if (cad != "retrieved" && cad != "annotated") {
    return absl::InvalidArgumentError(
        absl::StrCat("--cad: unknown '", cad, "' (retrieved or annotated)"));
  }
  return absl::OkStatus();
}

absl::StatusOr<PoseEvaluation> EvaluatePose(const PoseEvalOptions& options) {
  DMASK_RETURN_IF_ERROR(options.Check());
  const int threads = options.threads > 0 ? options.threads : HardwareThreads();
  torch::set_num_threads(threads);
  PoseNetConfig config;
  DMASK_ASSIGN_OR_RETURN(Stage1Net stage1, LoadStage1(options.model, &config));
  PoseEvaluation evaluation;
  evaluation.grid.azimuth_bins = config.azimuth_bins;
  evaluation.grid.elevation_bins = config.elevation_bins;
  if (config.input == "features" && options.features.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat("eval needs --features FILE: ", options.model, " reads mid-level features"));
  }
  DMASK_ASSIGN_OR_RETURN(
      PoseSamples samples,
      LoadStage1Samples(config, options.dataset, options.annotations, options.features, threads));
  DMASK_ASSIGN_OR_RETURN(const Stage1Predictions predictions, PredictStage1(stage1, samples));
  PoseEvalSection first =
      Section("stage1", predictions.azimuth.argmax(1), predictions.elevation.argmax(1), samples);
  first.top2 = ScoreStage1(predictions, samples, 2);
  first.has_top2 = true;
  evaluation.sections.push_back(std::move(first));
  if (options.cache.empty()) return evaluation;

  DMASK_ASSIGN_OR_RETURN(const auto cache, CacheReader::Open(options.cache));
  if (cache->options().grid.azimuth_bins != config.azimuth_bins ||
      cache->options().grid.elevation_bins != config.elevation_bins) {
    return absl::InvalidArgumentError(
        absl::StrCat(options.cache, " holds a ", cache->options().grid.azimuth_bins, "×",
                     cache->options().grid.elevation_bins, " grid; the model has ",
                     config.azimuth_bins, "×", config.elevation_bins, " bins"));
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
  return evaluation;
}

nlohmann::json PoseEvaluationToJson(const PoseEvaluation& evaluation) {
  nlohmann::json json = {{"azimuth_bins", evaluation.grid.azimuth_bins},
                         {"elevation_bins", evaluation.grid.elevation_bins},
                         {"azimuth_overlap_degrees", evaluation.grid.AzimuthOverlap()}};
  if (!evaluation.cad.empty()) {
    json["cad"] = evaluation.cad;
    json["two_stage_rule"] = evaluation.default_rule;
  }
  if (evaluation.cad_agreement >= 0) json["retrieved_cad_agreement"] = evaluation.cad_agreement;
  for (const PoseEvalSection& section : evaluation.sections) {
    nlohmann::json entry = PoseAccuracyToJson(section.top1);
    if (section.has_top2) entry["top2"] = PoseAccuracyToJson(section.top2);
    entry["azimuth_confusion"] = ConfusionJson(section.azimuth_confusion);
    entry["elevation_confusion"] = ConfusionJson(section.elevation_confusion);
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
                    section.has_top2 ? " azimuth top-2 |" : "", "\n|---|---|---|---|",
                    section.has_top2 ? "---|" : "", "\n");
    for (const auto& [category, accuracy] : section.top1.per_category) {
      absl::StrAppendFormat(&text, "| %s | %d | %.2f | %.2f |", category, accuracy.samples,
                            100 * accuracy.azimuth, 100 * accuracy.elevation);
      if (section.has_top2) {
        absl::StrAppendFormat(&text, " %.2f |",
                              100 * section.top2.per_category.at(category).azimuth);
      }
      text += "\n";
    }
    absl::StrAppendFormat(&text, "| **mean** | %d | %.2f | %.2f |", section.top1.all.samples,
                          100 * section.top1.mean_azimuth, 100 * section.top1.mean_elevation);
    if (section.has_top2) absl::StrAppendFormat(&text, " %.2f |", 100 * section.top2.mean_azimuth);
    text += "\n\n";
  }
  if (!evaluation.cad.empty()) {
    absl::StrAppend(&text, "two_stage: the ", evaluation.default_rule, " rule; stage 2 saw the ",
                    evaluation.cad, " CAD model.\n");
  }
  if (evaluation.cad_agreement >= 0) {
    absl::StrAppendFormat(&text, "The retrieved CAD model is the annotated one for %.1f %%.\n",
                          100 * evaluation.cad_agreement);
  }
  return text;
}

}  // namespace dmask
