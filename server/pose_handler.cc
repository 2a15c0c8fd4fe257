#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "codec/image_io.h"  // the cv::IMREAD_* flags
#include "dataset/pix3d.h"
#include "index/exact_retrieval.h"
#include "index/query_mask.h"
#include "index/template_matcher.h"
#include "server/handlers.h"
#include "server/wire.h"

namespace dmask {

grpc::Status AnswerPoses(const Call& call, const PoseModel* pose,
                         const MaskPoseEstimator& mask_pose,
                         const std::vector<const v1::EstimatePoseRequest*>& requests,
                         const std::vector<v1::PoseEstimate*>& replies, const std::string& prefix) {
  const ServingState& state = call.state;
  QueryMaskOptions limits;
  std::vector<PoseQuery> queries;  // with an image
  std::vector<MaskPoseQuery> mask_queries;
  std::vector<size_t> query_request, mask_query_request;  // index into requests
  std::vector<v1::MaskEncoding> encodings;
  for (size_t i = 0; i < requests.size(); ++i) {
    const v1::EstimatePoseRequest& request = *requests[i];
    const std::string field = prefix.empty() ? "" : absl::StrCat(prefix, "[", i, "].");
    absl::StatusOr<v1::MaskEncoding> encoding = EncodingOf(request.dmask_encoding());
    if (!encoding.ok()) return Invalid(absl::StrCat(field, "dmask_", encoding.status().message()));
    encodings.push_back(*encoding);
    absl::StatusOr<cv::Mat1b> mask = DecodeObjectMask(request.mask(), limits, field + "mask");
    if (!mask.ok()) return ToGrpc(mask.status());
    if (request.image().empty()) {
      if (request.has_box()) {
        return Invalid(absl::StrCat(field,
                                    "box: only with an image (a pose from the mask "
                                    "alone takes the mask's own box)"));
      }
      MaskPoseQuery query;
      query.mask = *mask;
      query.category = request.category();
      query.cad_id = request.cad_id();
      query.refine = request.refine();
      mask_queries.push_back(std::move(query));
      mask_query_request.push_back(i);
      continue;
    }
    if (pose == nullptr) {
      return grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                          absl::StrCat(field,
                                       "image: this server has no pose model (start it with "
                                       "dmask serve --model DIR); send no image for a pose "
                                       "from the mask alone"));
    }
    PoseQuery query;
    absl::StatusOr<cv::Mat> image =
        DecodeImage(request.image(), field + "image", limits, cv::IMREAD_COLOR);
    if (!image.ok()) return ToGrpc(image.status());
    query.image = *image;
    query.mask = *mask;
    if (request.has_box()) {
      query.box = cv::Rect2d(request.box().x(), request.box().y(), request.box().width(),
                             request.box().height());
      if (!(query.box.width > 0 && query.box.height > 0)) {
        return Invalid(absl::StrCat(field, "box: width and height must be positive numbers"));
      }
    }
    query.category = request.category();
    query.cad_id = request.cad_id();
    query.refine = request.refine();
    queries.push_back(std::move(query));
    query_request.push_back(i);
  }
  const RetrieveFunction retrieve = [&](const RetrievalRequest& retrieval) {
    return state.index ? state.index->Retrieve(retrieval)
                       : RetrieveExact(state.gallery(), retrieval, TemplateMatchOptions(),
                                       call.options.worker_threads);
  };
  // An estimator's errors say "query N: ..." in its own numbering: name the
  // request instead (queries[i] in a batch, nothing for a single one).
  auto failed = [&](const absl::Status& status, const std::vector<size_t>& numbering) {
    std::string message(status.message());
    for (size_t q = 0; q < numbering.size(); ++q) {
      const std::string own = absl::StrCat("query ", q, ": ");
      if (!absl::StartsWith(message, own)) continue;
      const std::string rest = message.substr(own.size());
      message = prefix.empty() ? rest : absl::StrCat(prefix, "[", numbering[q], "]: ", rest);
      break;
    }
    return ToGrpc(absl::Status(status.code(), message));
  };
  const int mask_size = state.cache->options().mask_size;
  auto fill_common = [&](size_t i, const std::string& cad_id, int azimuth_bin, int elevation_bin,
                         bool refined, const RefinedPose& refined_pose) -> grpc::Status {
    v1::PoseEstimate* reply = replies[i];
    reply->mutable_bin()->set_azimuth(azimuth_bin);
    reply->mutable_bin()->set_elevation(elevation_bin);
    const GridSpec& grid = state.cache->options().grid;
    reply->set_azimuth_deg(grid.AzimuthCenter(azimuth_bin));
    reply->set_elevation_deg(grid.ElevationCenter(elevation_bin));
    reply->set_cad_id(cad_id);
    reply->set_instance(Pix3dInstanceOf(cad_id));
    reply->set_mask_size(mask_size);
    absl::StatusOr<const uint8_t*> dmask =
        state.cache->Mask(*state.cache->Find(cad_id), grid.ViewIndex(azimuth_bin, elevation_bin));
    if (!dmask.ok()) return ToGrpc(dmask.status());
    FillMask(*dmask, mask_size, azimuth_bin, elevation_bin, encodings[i], reply->mutable_dmask());
    if (refined) {
      v1::ContinuousPose* out = reply->mutable_refined();
      out->set_azimuth_deg(refined_pose.angles.azimuth_deg);
      out->set_elevation_deg(refined_pose.angles.elevation_deg);
      out->set_inplane_deg(refined_pose.angles.inplane_deg);
      out->set_iou(static_cast<float>(refined_pose.iou));
    }
    return grpc::Status::OK;
  };

  if (!queries.empty()) {
    absl::StatusOr<std::vector<PoseAnswer>> answers =
        pose->Estimate(queries, *state.cache, retrieve);
    if (!answers.ok()) return failed(answers.status(), query_request);
    for (size_t q = 0; q < answers->size(); ++q) {
      const PoseAnswer& answer = (*answers)[q];
      const size_t i = query_request[q];
      v1::PoseEstimate* reply = replies[i];
      reply->set_method("two-stage");
      for (const double p : answer.azimuth_probabilities) reply->add_azimuth_probabilities(p);
      for (const double p : answer.elevation_probabilities) reply->add_elevation_probabilities(p);
      for (const PoseCandidate& candidate : answer.candidates) {
        v1::PoseCandidate* out = reply->add_candidates();
        out->set_azimuth_bin(candidate.azimuth_bin);
        out->set_probability(static_cast<float>(candidate.probability));
        out->set_score(static_cast<float>(candidate.score));
      }
      reply->set_category(answer.category);
      reply->set_cad_retrieved(answer.cad_retrieved);
      reply->set_retrieval_score(static_cast<float>(answer.retrieval_score));
      grpc::Status filled = fill_common(i, answer.cad_id, answer.azimuth_bin, answer.elevation_bin,
                                        answer.refined, answer.refined_pose);
      if (!filled.ok()) return filled;
    }
  }
  if (!mask_queries.empty()) {
    absl::StatusOr<std::vector<MaskPoseAnswer>> answers =
        mask_pose.Estimate(mask_queries, *state.cache, retrieve);
    if (!answers.ok()) return failed(answers.status(), mask_query_request);
    for (size_t q = 0; q < answers->size(); ++q) {
      const MaskPoseAnswer& answer = (*answers)[q];
      const size_t i = mask_query_request[q];
      v1::PoseEstimate* reply = replies[i];
      reply->set_method("mask");
      reply->set_category(answer.category);
      reply->set_cad_retrieved(answer.cad_retrieved);
      reply->set_retrieval_score(answer.score);
      for (const MaskPoseAnswer::Candidate& candidate : answer.ranked) {
        v1::RankedModel* out = reply->add_ranked();
        out->set_cad_id(candidate.cad_id);
        out->set_instance(candidate.instance);
        out->set_iou(static_cast<float>(candidate.iou));
        out->set_fit(static_cast<float>(candidate.fit));
      }
      grpc::Status filled = fill_common(i, answer.cad_id, answer.azimuth_bin, answer.elevation_bin,
                                        answer.refined, answer.refined_pose);
      if (!filled.ok()) return filled;
    }
  }
  return grpc::Status::OK;
}

}  // namespace dmask
