dmask_add_library(dmask_cli_args SRCS args.cc DEPS absl::strings absl::status absl::statusor)
dmask_add_executable(dmask SRCS main.cc DEPS dmask_cli_args dmask_index dmask_cache dmask_renderer dmask_util opencv_imgproc)
