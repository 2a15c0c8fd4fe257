dmask_add_library(dmask_client
  SRCS dmask_client.cc
  DEPS dmask_proto dmask_util gRPC::grpc++ absl::strings absl::status absl::statusor)
dmask_add_executable(dmask-client SRCS main.cc pose_picture.cc
  DEPS dmask_client dmask_util nlohmann_json::nlohmann_json absl::str_format opencv_imgcodecs
       opencv_imgproc)
