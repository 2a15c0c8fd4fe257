dmask_add_library(dmask_midlevel SRCS feature_extractor.cc object_crop.cc
  DEPS dmask_util torch opencv_core opencv_imgproc absl::strings absl::status absl::statusor)
