dmask_add_test(pix3d_test SRCS pix3d_test.cc DEPS dmask_dataset dmask_test_support)
