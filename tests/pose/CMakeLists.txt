dmask_add_test(stage1_test SRCS stage1_test.cc DEPS dmask_pose dmask_test_support torch)
