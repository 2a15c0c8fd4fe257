dmask_add_test(dmask_cli_test SRCS dmask_cli_test.cc
  DEPS dmask_test_support dmask_util nlohmann_json::nlohmann_json opencv_imgcodecs opencv_imgproc opencv_core
       absl::strings)
add_dependencies(dmask_cli_test dmask)
