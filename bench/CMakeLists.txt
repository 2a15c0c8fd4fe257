dmask_add_executable(dmask_render_bench SRCS render_bench.cc
  DEPS dmask_renderer dmask_util nlohmann_json::nlohmann_json)
