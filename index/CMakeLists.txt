dmask_add_library(dmask_index
  SRCS query_mask.cc
  DEPS dmask_renderer dmask_util opencv_core opencv_imgproc opencv_imgcodecs)
