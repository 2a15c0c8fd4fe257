dmask_add_library(dmask_client
  SRCS dmask_client.cc
  DEPS dmask_proto gRPC::grpc++ absl::statusor
  PRIVATE_DEPS dmask_util absl::strings absl::status)
dmask_add_executable(dmask-client SRCS main.cc pose_picture.cc
  DEPS dmask_client dmask_util nlohmann_json::nlohmann_json absl::str_format dmask_codec
       opencv_imgproc)
