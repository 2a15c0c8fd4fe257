dmask_add_library(dmask_pose_test_data SRCS pose_test_data.cc
  DEPS dmask_cache dmask_midlevel_data dmask_renderer dmask_util nlohmann_json::nlohmann_json
       opencv_imgcodecs opencv_core absl::strings absl::status absl::statusor)
dmask_add_test(stage1_test SRCS stage1_test.cc DEPS dmask_posenet_training dmask_pose_test_data dmask_test_support torch)
dmask_add_test(stage2_test SRCS stage2_test.cc DEPS dmask_posenet_training dmask_pose_test_data dmask_test_support torch)
dmask_add_test(dmask_bank_test SRCS dmask_bank_test.cc DEPS dmask_posenet dmask_pose_test_data dmask_test_support torch)
