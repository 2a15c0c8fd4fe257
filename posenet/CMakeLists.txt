# The paper's two-stage pose networks: training, evaluation and the estimator
# (posenet/pose_estimator.h, a pose/pose_model.h PoseModel).
dmask_add_library(dmask_posenet SRCS dmask_bank.cc evaluate.cc pose_data.cc pose_estimator.cc pose_net.cc stage1.cc stage2.cc training_loop.cc
  DEPS dmask_pose dmask_index dmask_cache dmask_midlevel dmask_dataset dmask_renderer torch nlohmann_json::nlohmann_json
       opencv_core absl::status absl::statusor absl::strings
  PRIVATE_DEPS dmask_util)
