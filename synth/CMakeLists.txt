# The camera table is data: it is embedded from the .tsv at build time.
set(DMASK_CAMERA_TSV ${CMAKE_CURRENT_SOURCE_DIR}/data/pix3d_s1_test_cameras.tsv)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${DMASK_CAMERA_TSV})
file(READ ${DMASK_CAMERA_TSV} DMASK_CAMERA_TSV_TEXT)
configure_file(data/camera_prior_data.cc.in ${CMAKE_CURRENT_BINARY_DIR}/camera_prior_data.cc @ONLY)

dmask_add_library(dmask_synth
  SRCS camera_prior.cc ${CMAKE_CURRENT_BINARY_DIR}/camera_prior_data.cc dataset_sheet.cc scene_parts.cc synth.cc walk.cc
  DEPS dmask_dataset dmask_renderer nlohmann_json::nlohmann_json opencv_core absl::statusor
  PRIVATE_DEPS dmask_codec dmask_scene dmask_util opencv_imgproc Eigen3::Eigen absl::strings
       absl::str_format absl::status)
