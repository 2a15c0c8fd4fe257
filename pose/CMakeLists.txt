dmask_add_library(dmask_pose SRCS pose_data.cc pose_net.cc stage1.cc training_loop.cc
  DEPS dmask_midlevel dmask_dataset dmask_util torch nlohmann_json::nlohmann_json absl::strings
  absl::status absl::statusor)
