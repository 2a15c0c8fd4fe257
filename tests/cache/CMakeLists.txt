dmask_add_test(cache_test SRCS cache_test.cc DEPS dmask_cache dmask_test_support)
dmask_add_test(precompute_test SRCS precompute_test.cc DEPS dmask_cache dmask_test_support)
add_dependencies(precompute_test dmask)
