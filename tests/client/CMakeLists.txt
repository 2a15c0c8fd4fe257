dmask_add_test(dmask_client_test SRCS dmask_client_test.cc
  DEPS dmask_client dmask_test_support)
add_dependencies(dmask_client_test dmask-client)
