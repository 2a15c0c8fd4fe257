#include "posenet/pose_estimator.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "index/query_mask.h"
#include "midlevel/object_crop.h"
#include "pose/pose_query.h"
#include "posenet/dmask_bank.h"
#include "posenet/model_files.h"
#include "util/file.h"
#include "util/hash.h"
#include "util/status.h"

namespace dmask {
namespace {

// The query's box, checked: finite, inside the image, not empty.
absl::StatusOr<cv::Rect2d> CheckedBox(const PoseQuery& query, size_t index) {
  if (query.image.empty()) return QueryError(index, "the image is empty");
  if (query.mask.size() != query.image.size()) {
    return QueryError(index, absl::StrCat("the mask is ", query.mask.cols, "x", query.mask.rows,
                                          ", the image ", query.image.cols, "x", query.image.rows));
  }
  if (cv::countNonZero(query.mask) == 0) return QueryError(index, "the mask is empty");
  cv::Rect2d box = query.box;
  for (const double value : {box.x, box.y, box.width, box.height}) {
    if (!std::isfinite(value)) return QueryError(index, "the box is not finite");
  }
  if (box.width <= 0 || box.height <= 0) box = cv::boundingRect(query.mask);
  const cv::Rect2d image(0, 0, query.image.cols, query.image.rows);
  if ((box & image).area() <= 0) {
    return QueryError(index, absl::StrCat("the box [", box.x, ", ", box.y, ", ", box.width, "x",
                                          box.height, "] misses the image"));
  }
  return box;
}

}  // namespace

absl::StatusOr<std::unique_ptr<PoseEstimator>> PoseEstimator::Load(
    const std::string& model_dir, const PoseModelOptions& options) {
  DMASK_RETURN_IF_ERROR(options.Check());
  std::unique_ptr<PoseEstimator> estimator(new PoseEstimator());
  estimator->model_dir_ = model_dir;
  estimator->options_ = options;
  torch::set_num_threads(options.threads);
  PoseNetConfig config;
  DMASK_ASSIGN_OR_RETURN(estimator->stage1_, LoadStage1(model_dir, &config));
  if (config.input != "features") {
    return absl::InvalidArgumentError(
        absl::StrCat(model_dir, ": this stage 1 reads ", config.input, ", not mid-level features"));
  }
  DMASK_ASSIGN_OR_RETURN(estimator->stage2_, LoadStage2(model_dir, &estimator->candidates_));
  estimator->grid_ = config.grid;
  const std::string json_path = model_dir + "/stage1.json";
  DMASK_ASSIGN_OR_RETURN(const nlohmann::json json, internal::ReadJsonObject(json_path));
  estimator->crop_margin_ = json.value("crop_margin", 0.0);
  const nlohmann::json encoders = json.value("encoders", nlohmann::json::array());
  if (encoders.empty() || estimator->crop_margin_ < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat(json_path, " names no encoders or crop: train stage 1 again with this dmask"));
  }
  int channels = 0;
  for (const nlohmann::json& entry : encoders) {
    EncoderSpec spec;
    spec.task = entry.value("task", "");
    const std::filesystem::path path = entry.value("path", "");
    spec.path =
        path.is_absolute() ? path.string() : (std::filesystem::path(model_dir) / path).string();
    spec.input_size = entry.value("input_size", 0);
    DMASK_ASSIGN_OR_RETURN(const Hash128 hash, HashFile(spec.path));
    if (hash.ToHex() != entry.value("hash", "")) {
      return absl::FailedPreconditionError(
          absl::StrCat("encoder '", spec.task, "' (", spec.path,
                       ") is not the file stage 1 was trained on (", json_path, ")"));
    }
    DMASK_ASSIGN_OR_RETURN(auto extractor, FeatureExtractor::Create(spec));
    estimator->encoders_.push_back(std::move(extractor));
    channels += kFeatureChannels;
  }
  if (channels != config.input_channels) {
    return absl::InvalidArgumentError(absl::StrCat(json_path, ": the encoders give ", channels,
                                                   " channels, stage 1 takes ",
                                                   config.input_channels));
  }
  return estimator;
}

absl::StatusOr<std::vector<PoseAnswer>> PoseEstimator::Estimate(
    const std::vector<PoseQuery>& queries, const CacheReader& cache,
    const RetrieveFunction& retrieve) const {
  if (queries.empty()) return std::vector<PoseAnswer>();
  if (cache.options().grid.azimuth_bins != grid_.azimuth_bins ||
      cache.options().grid.elevation_bins != grid_.elevation_bins) {
    return absl::FailedPreconditionError(
        absl::StrCat("the cache's grid (", cache.options().grid.azimuth_bins, "x",
                     cache.options().grid.elevation_bins, ") is not the model's (",
                     grid_.azimuth_bins, "x", grid_.elevation_bins, ")"));
  }
  std::vector<cv::Rect2d> boxes;
  for (size_t i = 0; i < queries.size(); ++i) {
    DMASK_ASSIGN_OR_RETURN(const cv::Rect2d box, CheckedBox(queries[i], i));
    boxes.push_back(box);
  }
  std::vector<PoseAnswer> answers(queries.size());
  DMASK_RETURN_IF_ERROR(ChooseModels(queries, cache, retrieve, &answers));
  try {
    torch::NoGradGuard no_grad;
    PoseSamples mirrored;
    PoseSamples* const mirror = options_.mirror ? &mirrored : nullptr;
    DMASK_ASSIGN_OR_RETURN(const PoseSamples samples, Samples(queries, boxes, mirror));
    DMASK_RETURN_IF_ERROR(Predict(samples, mirror, cache, &answers));
  } catch (const c10::Error& error) {
    return absl::InternalError(
        absl::StrCat("pose estimation failed: ", error.what_without_backtrace()));
  }
  DMASK_RETURN_IF_ERROR(Refine(queries, cache, &answers));
  return answers;
}

absl::Status PoseEstimator::ChooseModels(const std::vector<PoseQuery>& queries,
                                         const CacheReader& cache, const RetrieveFunction& retrieve,
                                         std::vector<PoseAnswer>* answers) const {
  QueryMaskOptions mask_options;
  mask_options.mask_size = cache.options().mask_size;
  for (size_t i = 0; i < queries.size(); ++i) {
    PoseAnswer& answer = (*answers)[i];
    std::vector<uint8_t> packed;  // only retrieval reads it
    if (queries[i].cad_id.empty()) {
      absl::StatusOr<std::vector<uint8_t>> normalized =
          NormalizeMask(queries[i].mask, mask_options);
      if (!normalized.ok()) return QueryError(i, normalized.status().message());
      packed = *std::move(normalized);
    }
    DMASK_ASSIGN_OR_RETURN(
        const CadChoice choice,
        ChooseCadModel(i, queries[i].cad_id, queries[i].category, packed.data(), cache, retrieve));
    answer.cad_id = choice.models.front().model_id;
    answer.category = choice.models.front().category;
    answer.cad_retrieved = choice.retrieved;
    answer.retrieval_score = choice.models.front().score;
  }
  return absl::OkStatus();
}

absl::StatusOr<PoseSamples> PoseEstimator::Samples(const std::vector<PoseQuery>& queries,
                                                   const std::vector<cv::Rect2d>& boxes,
                                                   PoseSamples* mirrored) const {
  const int64_t n = static_cast<int64_t>(queries.size());
  const int side = Stage2Side(stage2_->config);
  // Features: each encoder at its input size, encoders of one size sharing
  // crops. Mirroring, the mirrored crops (flipped along their width, as
  // dmask features --mirror flips them) follow the crops in one batch.
  std::map<int, torch::Tensor> crops_by_size;
  std::vector<torch::Tensor> features;
  for (const auto& encoder : encoders_) {
    const int size = encoder->spec().input_size;
    if (!crops_by_size.count(size)) {
      ObjectCropOptions crop;
      crop.size = size;
      crop.margin = crop_margin_;
      torch::Tensor crops = torch::empty({n, 3, size, size});
      for (int64_t i = 0; i < n; ++i) {
        const size_t q = static_cast<size_t>(i);
        absl::StatusOr<cv::Mat3f> rgb = CropObject(queries[q].image, boxes[q], crop);
        if (!rgb.ok()) return QueryError(q, std::string(rgb.status().message()));
        CropToChannels(*rgb, crops[i]);
      }
      crops_by_size[size] = mirrored != nullptr ? torch::cat({crops, crops.flip({3})}) : crops;
    }
    DMASK_ASSIGN_OR_RETURN(torch::Tensor out, encoder->Extract(crops_by_size[size]));
    features.push_back(out);
  }
  PoseSamples samples;
  samples.grid = grid_;
  samples.crop_margin = crop_margin_;
  const torch::Tensor all_features = torch::cat(features, 1);
  samples.features = all_features.narrow(0, 0, n);
  // Each query's mask as 0/1 floats, once: stage 2 and (when it reads one) stage 1 crop it.
  std::vector<cv::Mat1f> objects(queries.size());
  for (size_t q = 0; q < queries.size(); ++q) {
    const cv::Mat1b object = queries[q].mask > 0;
    object.convertTo(objects[q], CV_32F, 1.0 / 255.0);
  }
  DMASK_ASSIGN_OR_RETURN(samples.masks, CropMasks(objects, boxes, side));
  const int stage1_side = stage1_->config.mask_side;
  if (stage1_side == side) {
    samples.stage1_masks = samples.masks;
  } else if (stage1_side != 0) {
    DMASK_ASSIGN_OR_RETURN(samples.stage1_masks, CropMasks(objects, boxes, stage1_side));
  }
  for (int64_t i = 0; i < n; ++i) samples.images.push_back(absl::StrCat("query ", i));
  if (mirrored != nullptr) {
    *mirrored = samples;
    mirrored->mirrored = true;
    mirrored->features = all_features.narrow(0, n, n);
    if (samples.stage1_masks.defined()) mirrored->stage1_masks = samples.stage1_masks.flip({3});
  }
  return samples;
}

absl::StatusOr<torch::Tensor> PoseEstimator::CropMasks(const std::vector<cv::Mat1f>& objects,
                                                       const std::vector<cv::Rect2d>& boxes,
                                                       int side) const {
  const int64_t n = static_cast<int64_t>(objects.size());
  torch::Tensor masks = torch::empty({n, 1, side, side}, torch::kUInt8);
  ObjectCropOptions mask_crop;
  mask_crop.size = side;
  mask_crop.margin = crop_margin_;
  for (int64_t i = 0; i < n; ++i) {
    const size_t q = static_cast<size_t>(i);
    DMASK_ASSIGN_OR_RETURN(const cv::Mat cropped, CropPlanes(objects[q], boxes[q], mask_crop));
    cv::Mat1b bytes;
    cropped.convertTo(bytes, CV_8U, 255.0);
    std::memcpy(masks[i].data_ptr<uint8_t>(), bytes.data,
                static_cast<size_t>(side) * static_cast<size_t>(side));
  }
  return masks;
}

absl::Status PoseEstimator::Predict(const PoseSamples& samples, const PoseSamples* mirrored,
                                    const CacheReader& cache,
                                    std::vector<PoseAnswer>* answers) const {
  const int side = Stage2Side(stage2_->config);
  DMASK_ASSIGN_OR_RETURN(Stage1Predictions stage1, PredictStage1(stage1_, samples));
  if (mirrored != nullptr) {
    DMASK_ASSIGN_OR_RETURN(const Stage1Predictions of_mirror, PredictStage1(stage1_, *mirrored));
    stage1 = AverageMirrored(stage1, of_mirror);
  }
  std::vector<std::string> models;
  models.reserve(answers->size());
  for (const PoseAnswer& answer : *answers) models.push_back(answer.cad_id);
  DMASK_ASSIGN_OR_RETURN(const DMaskBank bank,
                         DMaskBank::Create(cache, models, side, crop_margin_, 1));
  DMASK_ASSIGN_OR_RETURN(const torch::Tensor rows, bank.Rows(models));
  DMASK_ASSIGN_OR_RETURN(const TwoStagePredictions chosen,
                         PredictTwoStage(stage2_, stage1, samples, bank, rows, candidates_));
  const torch::Tensor azimuth = chosen.Choose(kDefaultCandidateRule);
  for (int64_t i = 0; i < static_cast<int64_t>(answers->size()); ++i) {
    PoseAnswer& answer = (*answers)[static_cast<size_t>(i)];
    answer.azimuth_bin = static_cast<int>(azimuth[i].item<int64_t>());
    answer.elevation_bin = static_cast<int>(chosen.elevation[i].item<int64_t>());
    answer.azimuth_deg = grid_.AzimuthCenter(answer.azimuth_bin);
    answer.elevation_deg = grid_.ElevationCenter(answer.elevation_bin);
    answer.dmask_view = grid_.ViewIndex(answer.azimuth_bin, answer.elevation_bin);
    const torch::Tensor az = stage1.azimuth[i].contiguous(), el = stage1.elevation[i].contiguous();
    answer.azimuth_probabilities.assign(az.data_ptr<float>(), az.data_ptr<float>() + az.numel());
    answer.elevation_probabilities.assign(el.data_ptr<float>(), el.data_ptr<float>() + el.numel());
    for (int64_t c = 0; c < chosen.candidates.size(1); ++c) {
      answer.candidates.push_back({static_cast<int>(chosen.candidates[i][c].item<int64_t>()),
                                   chosen.probabilities[i][c].item<double>(),
                                   chosen.scores[i][c].item<double>()});
    }
  }
  return absl::OkStatus();
}

absl::Status PoseEstimator::Refine(const std::vector<PoseQuery>& queries, const CacheReader& cache,
                                   std::vector<PoseAnswer>* answers) const {
  // The queries that ask for it, spread over the threads.
  std::vector<RefineTask> tasks(queries.size());
  for (size_t i = 0; i < queries.size(); ++i) {
    if (!queries[i].refine) continue;
    tasks[i].query = i;
    tasks[i].mask = &queries[i].mask;
    tasks[i].cad_id = (*answers)[i].cad_id;
    tasks[i].starts = {{(*answers)[i].azimuth_deg, (*answers)[i].elevation_deg}};
  }
  DMASK_ASSIGN_OR_RETURN(const std::vector<std::vector<RefinedStart>> refined,
                         RefineEach(tasks, cache, &meshes_, refine_options_, options_.threads));
  for (size_t i = 0; i < queries.size(); ++i) {
    const std::optional<RefinedPose> pose = ChooseRefined(
        refined[i], [](const RefinedPose& pose) { return pose.iou; }, 0);
    if (!pose) continue;
    (*answers)[i].refined_pose = *pose;
    (*answers)[i].refined = true;
  }
  return absl::OkStatus();
}

}  // namespace dmask
