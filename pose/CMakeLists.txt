dmask_add_library(dmask_pose SRCS dmask_bank.cc evaluate.cc mask_pose.cc pose_data.cc pose_estimator.cc pose_net.cc pose_query.cc refine.cc stage1.cc stage2.cc symmetry.cc training_loop.cc
  DEPS dmask_index dmask_cache dmask_midlevel dmask_dataset dmask_renderer torch nlohmann_json::nlohmann_json
       opencv_core absl::status absl::statusor absl::strings
  PRIVATE_DEPS dmask_util)
