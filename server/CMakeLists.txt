dmask_add_library(dmask_server
  SRCS dmask_server.cc metrics.cc
  DEPS absl::status absl::statusor
  PRIVATE_DEPS dmask_proto dmask_pose dmask_index dmask_cache dmask_renderer dmask_util gRPC::grpc++
       gRPC::grpc++_reflection opencv_imgcodecs absl::strings absl::synchronization)
target_compile_definitions(dmask_server PRIVATE DMASK_VERSION="${PROJECT_VERSION}")
