dmask_add_test(feature_extractor_test SRCS feature_extractor_test.cc
  DEPS dmask_midlevel dmask_test_support torch)
dmask_add_test(object_crop_test SRCS object_crop_test.cc DEPS dmask_midlevel opencv_imgproc)
dmask_add_test(feature_file_test SRCS feature_file_test.cc
  DEPS dmask_midlevel dmask_synth dmask_test_support torch)
dmask_add_test(own_encoder_test SRCS own_encoder_test.cc
  DEPS dmask_midlevel dmask_synth dmask_test_support torch)
