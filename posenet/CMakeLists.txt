# The paper's two-stage pose networks, in three libraries:
#   dmask_posenet_options   what they are built, trained and evaluated with
#                           (posenet/options.h), without libtorch: dmask
#                           binds these to its flags;
#   dmask_posenet           inference: the networks, stage 1 and stage 2
#                           predictions and the estimator (a pose/pose_model.h
#                           PoseModel), no optimizer;
#   dmask_posenet_training  training (posenet/training.h), scoring and
#                           `dmask eval` (posenet/evaluate.h).
dmask_add_library(dmask_posenet_options SRCS options.cc
  DEPS dmask_pose dmask_renderer absl::status
  PRIVATE_DEPS dmask_midlevel_data dmask_util absl::strings)
dmask_add_library(dmask_posenet
  SRCS dmask_bank.cc model_files.cc pose_data.cc pose_estimator.cc pose_net.cc stage1.cc stage2.cc
  DEPS dmask_posenet_options dmask_pose dmask_index dmask_cache dmask_midlevel dmask_dataset
       dmask_renderer torch nlohmann_json::nlohmann_json opencv_core absl::status absl::statusor
       absl::strings
  PRIVATE_DEPS dmask_util)
dmask_add_library(dmask_posenet_training
  SRCS accuracy.cc evaluate.cc stage1_training.cc stage2_training.cc training_loop.cc
  DEPS dmask_posenet dmask_posenet_options torch nlohmann_json::nlohmann_json absl::status
       absl::statusor
  PRIVATE_DEPS dmask_pose dmask_index dmask_cache dmask_midlevel dmask_dataset dmask_util
       absl::strings absl::str_format)
