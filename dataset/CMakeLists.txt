dmask_add_library(dmask_dataset SRCS camera_table.cc mask_degradation.cc pix3d.cc stats.cc view_prior.cc 
  DEPS dmask_renderer nlohmann_json::nlohmann_json opencv_core absl::statusor
  PRIVATE_DEPS dmask_util opencv_imgproc absl::strings absl::str_format absl::status)
