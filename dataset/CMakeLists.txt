dmask_add_library(dmask_dataset SRCS pix3d.cc DEPS dmask_renderer dmask_util
                      nlohmann_json::nlohmann_json absl::strings absl::status absl::statusor)
