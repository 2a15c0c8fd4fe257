dmask_add_library(dmask_cache
  SRCS cache.cc export.cc journal.cc merge.cc model_meshes.cc precompute.cc
  DEPS dmask_renderer dmask_util opencv_imgcodecs opencv_imgproc nlohmann_json::nlohmann_json)
