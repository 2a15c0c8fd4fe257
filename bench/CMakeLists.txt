dmask_add_executable(dmask_render_bench SRCS render_bench.cc
  DEPS dmask_renderer dmask_util nlohmann_json::nlohmann_json)
dmask_add_executable(dmask_retrieval_bench SRCS retrieval_bench.cc
  DEPS dmask_index dmask_dataset dmask_cache dmask_renderer dmask_util nlohmann_json::nlohmann_json
       opencv_imgproc absl::strings)
dmask_add_executable(dmask_index_scaling_bench SRCS index_scaling_bench.cc
  DEPS dmask_index dmask_cache dmask_renderer dmask_util nlohmann_json::nlohmann_json
       opencv_imgproc absl::strings)
dmask_add_executable(dmask_grpc_load_bench SRCS grpc_load_bench.cc
  DEPS dmask_proto dmask_index dmask_cache dmask_util gRPC::grpc++ nlohmann_json::nlohmann_json
       absl::strings absl::synchronization)
dmask_add_executable(dmask_pose_net_bench SRCS pose_net_bench.cc
  DEPS dmask_posenet dmask_util torch nlohmann_json::nlohmann_json)
dmask_add_executable(dmask_pose_latency_bench SRCS pose_latency_bench.cc
  DEPS dmask_client dmask_dataset dmask_util nlohmann_json::nlohmann_json)
dmask_add_executable(dmask_real_pix3d_bench SRCS real_pix3d_bench.cc
  DEPS dmask_pose dmask_index dmask_dataset dmask_cache dmask_renderer dmask_util
       nlohmann_json::nlohmann_json opencv_imgproc absl::strings)
dmask_add_executable(dmask_startup_bench SRCS startup_bench.cc
  DEPS dmask_util nlohmann_json::nlohmann_json)
dmask_add_executable(dmask_oracle_features SRCS oracle_features.cc
  DEPS dmask_midlevel dmask_dataset dmask_util nlohmann_json::nlohmann_json opencv_imgproc
       absl::strings)
