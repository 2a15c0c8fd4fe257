dmask_add_test(stage1_test SRCS stage1_test.cc DEPS dmask_pose dmask_test_support torch)
dmask_add_test(stage2_test SRCS stage2_test.cc DEPS dmask_pose dmask_test_support torch)
