dmask_add_library(dmask_server
  SRCS dmask_server.cc handlers.cc metrics.cc pose_handler.cc serving_state.cc wire.cc
  DEPS dmask_pose absl::status absl::statusor
  PRIVATE_DEPS dmask_proto dmask_index dmask_cache dmask_renderer dmask_util gRPC::grpc++
       gRPC::grpc++_reflection dmask_codec absl::strings absl::synchronization)
target_compile_definitions(dmask_server PRIVATE DMASK_VERSION="${PROJECT_VERSION}")
