# The frozen mid-level encoders, in three libraries:
#   dmask_midlevel_data      object crops, proxy targets, feature files and
#                            the encoders' options (midlevel/options.h),
#                            without libtorch: dmask binds these to its flags;
#   dmask_midlevel           the encoders at inference and `dmask features`;
#   dmask_midlevel_training  training dmask's own encoders and measuring
#                            their proxy tasks.
dmask_add_library(dmask_midlevel_data SRCS feature_file.cc object_crop.cc options.cc proxy_tasks.cc
  DEPS dmask_dataset dmask_util opencv_core absl::status absl::statusor
  PRIVATE_DEPS dmask_codec opencv_imgproc absl::strings)
dmask_add_library(dmask_midlevel SRCS compute_features.cc feature_extractor.cc own_encoder.cc
  DEPS dmask_midlevel_data dmask_dataset dmask_util torch nlohmann_json::nlohmann_json opencv_core
       absl::strings absl::status absl::statusor)
dmask_add_library(dmask_midlevel_training SRCS encoder_training.cc proxy_eval.cc
  DEPS dmask_midlevel dmask_midlevel_data torch nlohmann_json::nlohmann_json opencv_core
       absl::status absl::statusor
  PRIVATE_DEPS dmask_dataset dmask_plot dmask_util opencv_imgproc absl::strings
       absl::str_format)
