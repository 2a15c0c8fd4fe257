# The commands, their tables and every run that needs no network: dmask.
dmask_add_library(dmask_cli
  SRCS commands.cc dispatch.cc retriever.cc cache_commands.cc dataset_commands.cc
       index_commands.cc midlevel_commands.cc pose_commands.cc scene_commands.cc
       serve_commands.cc synth_commands.cc
  DEPS dmask_pose dmask_cache dmask_renderer dmask_util dmask_midlevel_data dmask_posenet_options
       nlohmann_json::nlohmann_json absl::status absl::statusor
  PRIVATE_DEPS dmask_server dmask_plot dmask_index dmask_scene dmask_synth dmask_dataset dmask_codec
       opencv_imgproc absl::strings absl::str_format)

dmask_add_executable(dmask SRCS main.cc DEPS dmask_cli)

# The commands that need the pose networks (cli/network.h), and all the others.
dmask_add_executable(dmask-net
  SRCS network_main.cc midlevel_runs.cc pose_runs.cc serve_runs.cc
  DEPS dmask_cli dmask_posenet dmask_posenet_training dmask_midlevel dmask_midlevel_training
       dmask_plot dmask_dataset dmask_codec dmask_util
       absl::strings absl::str_format)
# The shipped models (models/), the default of `dmask eval --model`.
target_compile_definitions(dmask-net PRIVATE DMASK_MODELS_DIR="${PROJECT_SOURCE_DIR}/models")
# dmask hands network commands to dmask-net: building one builds both.
add_dependencies(dmask dmask-net)
