#pragma once

// Internal to server/: the answers of dmask.v1.DMaskService's unary calls,
// each from the state its call started on (server/serving_state.h). The
// Service in dmask_server.cc authorizes, times and logs each call and hands
// it here; a returned status is the call's.

#include <grpcpp/grpcpp.h>

#include <string>
#include <vector>

#include "dmask/v1/dmask.pb.h"
#include "pose/mask_pose.h"
#include "pose/pose_model.h"
#include "server/serving_state.h"

namespace dmask {

// The server's version, cache, index, grid and categories; `pose` may be null.
grpc::Status AnswerGetServerInfo(const Call& call, const PoseModel* pose, v1::ServerInfo* reply);
// A page of the models, of one category or all.
grpc::Status AnswerListModels(const Call& call, const v1::ListModelsRequest& request,
                              v1::ListModelsResponse* reply);
grpc::Status AnswerGetModel(const Call& call, const v1::GetModelRequest& request, v1::Model* reply);
// The D-masks of one model: the bins asked for, or all.
grpc::Status AnswerGetDMasks(const Call& call, const v1::GetDMasksRequest& request,
                             v1::GetDMasksResponse* reply);
// The best D-masks and models for a mask; with fine caches, reranked on them.
grpc::Status AnswerRetrieve(const Call& call, const v1::RetrieveRequest& request,
                            v1::RetrieveResponse* reply);
// The D-mask grid of an uploaded mesh.
grpc::Status AnswerRenderDMasks(const Call& call, const v1::RenderDMasksRequest& request,
                                v1::RenderDMasksResponse* reply);

// Decodes the requests (errors name the field, under `prefix`[i] for the
// batch form), runs the estimators and fills the replies: the two-stage
// model (`pose`, null when the server has none) for requests with an image,
// the mask alone (pose/mask_pose.h) for requests without one.
grpc::Status AnswerPoses(const Call& call, const PoseModel* pose,
                         const MaskPoseEstimator& mask_pose,
                         const std::vector<const v1::EstimatePoseRequest*>& requests,
                         const std::vector<v1::PoseEstimate*>& replies, const std::string& prefix);

}  // namespace dmask
