dmask_add_test(dmask_client_test SRCS dmask_client_test.cc
  DEPS dmask_client dmask_test_support)
target_compile_definitions(dmask_client_test PRIVATE
                           DMASK_CLIENT_BINARY="$<TARGET_FILE:dmask-client>")
add_dependencies(dmask_client_test dmask-client)
