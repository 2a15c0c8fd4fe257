dmask_add_test(synth_test SRCS synth_test.cc
  DEPS dmask_synth dmask_dataset dmask_renderer dmask_test_support dmask_util
       nlohmann_json::nlohmann_json opencv_core opencv_imgcodecs opencv_imgproc)
add_dependencies(synth_test dmask)
