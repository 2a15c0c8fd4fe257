dmask_add_test(image_io_test SRCS image_io_test.cc
  DEPS dmask_codec dmask_test_support dmask_util opencv_imgcodecs opencv_core)
