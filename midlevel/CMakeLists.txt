dmask_add_library(dmask_midlevel SRCS compute_features.cc feature_extractor.cc feature_file.cc object_crop.cc own_encoder.cc
  proxy_eval.cc proxy_tasks.cc
  DEPS dmask_dataset dmask_util torch nlohmann_json::nlohmann_json opencv_core absl::strings
       absl::status absl::statusor
  PRIVATE_DEPS dmask_codec dmask_plot dmask_renderer opencv_imgproc)
