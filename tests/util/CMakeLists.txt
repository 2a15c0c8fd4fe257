dmask_add_test(util_test SRCS util_test.cc DEPS dmask_util dmask_test_support)
dmask_add_test(flags_test SRCS flags_test.cc DEPS dmask_util)
