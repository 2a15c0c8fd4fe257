dmask_add_test(query_mask_test SRCS query_mask_test.cc
  DEPS dmask_index dmask_renderer dmask_test_support opencv_imgcodecs opencv_imgproc)
dmask_add_test(template_matcher_test SRCS template_matcher_test.cc
  DEPS dmask_index dmask_renderer dmask_test_support opencv_imgproc)
dmask_add_test(descriptor_test SRCS descriptor_test.cc DEPS dmask_index)
dmask_add_test(exact_retrieval_test SRCS exact_retrieval_test.cc
  DEPS dmask_index dmask_cache dmask_test_library dmask_test_support opencv_imgproc)
dmask_add_test(mask_index_test SRCS mask_index_test.cc
  DEPS dmask_index dmask_cache dmask_test_library dmask_test_support opencv_imgcodecs opencv_imgproc)
dmask_add_test(grey_png_test SRCS grey_png_test.cc
  DEPS dmask_index PkgConfig::LIBDEFLATE opencv_imgcodecs opencv_imgproc)
dmask_add_test(fine_rerank_test SRCS fine_rerank_test.cc
  DEPS dmask_index dmask_cache dmask_dataset dmask_renderer dmask_test_library dmask_test_support
       opencv_imgproc)
