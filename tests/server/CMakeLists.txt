dmask_add_test(server_test SRCS server_test.cc
  DEPS dmask_server dmask_client dmask_index dmask_cache dmask_test_support opencv_imgcodecs
       opencv_imgproc)
set_property(TARGET server_test APPEND PROPERTY COMPILE_DEFINITIONS
             DMASK_CLIENT_BINARY="$<TARGET_FILE:dmask-client>")
