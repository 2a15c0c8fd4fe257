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
# The pose server tests' trained model, built once per ctest run
# (tests/server/pose_server_fixture.h).
dmask_add_library(dmask_pose_server_fixture SRCS pose_server_fixture.cc
  DEPS absl::status
  PRIVATE_DEPS dmask_posenet_training dmask_midlevel dmask_pose_test_data dmask_test_support dmask_util)
dmask_add_executable(pose_server_fixture SRCS pose_server_fixture_main.cc
  DEPS dmask_pose_server_fixture)
set(DMASK_POSE_SERVER_FIXTURE ${CMAKE_CURRENT_BINARY_DIR}/pose_server_fixture.d)
add_test(NAME pose_server_fixture COMMAND pose_server_fixture ${DMASK_POSE_SERVER_FIXTURE}
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(pose_server_fixture PROPERTIES FIXTURES_SETUP pose_server_fixture)
dmask_add_test(pose_server_test SRCS pose_server_test.cc
  DEPS dmask_server dmask_client dmask_posenet dmask_pose_server_fixture dmask_pose_test_data
       dmask_test_support opencv_imgcodecs opencv_core
  PROPERTIES FIXTURES_REQUIRED pose_server_fixture
             ENVIRONMENT_MODIFICATION "DMASK_POSE_SERVER_FIXTURE=set:${DMASK_POSE_SERVER_FIXTURE}")
