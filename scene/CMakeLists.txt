dmask_add_library(dmask_scene
  SRCS boxes.cc fuse.cc label.cc label_sheet.cc posed_images.cc
  DEPS dmask_renderer nlohmann_json::nlohmann_json Eigen3::Eigen absl::statusor
  PRIVATE_DEPS dmask_codec dmask_dataset dmask_util opencv_core opencv_imgproc opencv_calib3d
       absl::flat_hash_map absl::strings absl::str_format absl::status)
