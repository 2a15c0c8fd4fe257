dmask_add_executable(dmask
  SRCS main.cc commands.cc retriever.cc cache_commands.cc dataset_commands.cc index_commands.cc
       midlevel_commands.cc pose_commands.cc serve_commands.cc synth_commands.cc
  DEPS dmask_server dmask_pose dmask_plot dmask_index dmask_midlevel dmask_synth dmask_dataset dmask_cache dmask_renderer dmask_util opencv_imgproc
       absl::str_format)
# The shipped models (models/), the default of `dmask eval --model`.
target_compile_definitions(dmask PRIVATE DMASK_MODELS_DIR="${PROJECT_SOURCE_DIR}/models")
