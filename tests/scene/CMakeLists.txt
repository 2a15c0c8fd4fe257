dmask_add_test(scene_test SRCS scene_test.cc
  DEPS dmask_scene dmask_synth dmask_dataset dmask_codec dmask_test_support dmask_util
       nlohmann_json::nlohmann_json opencv_core opencv_imgcodecs)
add_dependencies(scene_test dmask)
