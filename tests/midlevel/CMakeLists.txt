dmask_add_library(dmask_midlevel_test_data SRCS midlevel_test_data.cc
  DEPS dmask_midlevel dmask_test_support PRIVATE_DEPS dmask_synth dmask_util GTest::gtest)
dmask_add_test(feature_extractor_test SRCS feature_extractor_test.cc
  DEPS dmask_midlevel dmask_test_support torch)
dmask_add_test(object_crop_test SRCS object_crop_test.cc DEPS dmask_midlevel opencv_imgproc)
dmask_add_test(feature_file_test SRCS feature_file_test.cc
  DEPS dmask_midlevel dmask_synth dmask_test_support torch)
dmask_add_test(own_encoder_test SRCS own_encoder_test.cc
  DEPS dmask_midlevel dmask_midlevel_test_data dmask_test_support torch)
dmask_add_test(proxy_tasks_test SRCS proxy_tasks_test.cc
  DEPS dmask_midlevel dmask_midlevel_test_data dmask_test_support torch opencv_imgproc)
dmask_add_test(proxy_eval_test SRCS proxy_eval_test.cc
  DEPS dmask_midlevel dmask_midlevel_test_data dmask_test_support torch)
