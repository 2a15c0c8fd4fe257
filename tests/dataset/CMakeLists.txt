dmask_add_test(pix3d_test SRCS pix3d_test.cc DEPS dmask_dataset dmask_test_support)
dmask_add_test(dataset_stats_test SRCS stats_test.cc DEPS dmask_dataset dmask_test_support)
dmask_add_test(mask_degradation_test SRCS mask_degradation_test.cc DEPS dmask_dataset
               opencv_imgproc)
dmask_add_test(camera_table_test SRCS camera_table_test.cc DEPS dmask_dataset)
dmask_add_test(view_prior_test SRCS view_prior_test.cc DEPS dmask_dataset dmask_test_support)
