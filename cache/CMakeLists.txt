dmask_add_library(dmask_cache
  SRCS cache.cc coverage.cc export.cc journal.cc merge.cc model_meshes.cc precompute.cc
  DEPS dmask_renderer dmask_util nlohmann_json::nlohmann_json
  PRIVATE_DEPS dmask_codec opencv_imgproc)
