dmask_add_test(server_test SRCS server_test.cc
  DEPS dmask_server dmask_client dmask_index dmask_cache dmask_test_library dmask_test_support opencv_imgcodecs
       opencv_imgproc)
set_property(TARGET server_test APPEND PROPERTY COMPILE_DEFINITIONS
             DMASK_CLIENT_BINARY="$<TARGET_FILE:dmask-client>")
# The Python client with Debian's python3-grpcio (not pyenv's python).
add_test(NAME python_client_test
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/python_client_test.py
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(python_client_test PROPERTIES ENVIRONMENT
  "DMASK_BINARY=$<TARGET_FILE:dmask>;PYTHONPATH=${PROJECT_BINARY_DIR}/python:${PROJECT_SOURCE_DIR}/client/python")
dmask_add_test(pose_server_test SRCS pose_server_test.cc
  DEPS dmask_server dmask_client dmask_posenet dmask_pose_test_data dmask_midlevel dmask_test_support
       opencv_imgcodecs opencv_core)
