dmask_add_library(dmask_index
  SRCS exact_retrieval.cc mask_index.cc query_mask.cc template_matcher.cc
  DEPS dmask_cache dmask_renderer dmask_util opencv_core opencv_imgproc opencv_imgcodecs lz4)
