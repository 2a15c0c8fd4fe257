dmask_add_library(dmask_plot SRCS confusion_plot.cc line_plot.cc
  DEPS opencv_core
  PRIVATE_DEPS opencv_imgproc absl::strings absl::str_format)
