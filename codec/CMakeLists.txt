# The module that alone links OpenCV's imgcodecs (codec/image_io.h says why),
# put where a build's programs find it.
add_library(dmask_opencv_codecs MODULE opencv_codecs_module.cc)
target_compile_options(dmask_opencv_codecs PRIVATE ${DMASK_WARNINGS} -fvisibility=hidden)
target_include_directories(dmask_opencv_codecs PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(dmask_opencv_codecs PRIVATE opencv_imgcodecs opencv_core)
set(DMASK_MODULE_DIR ${CMAKE_BINARY_DIR}/lib)
set_target_properties(dmask_opencv_codecs PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${DMASK_MODULE_DIR}
                                                     PREFIX "lib")

dmask_add_library(dmask_codec SRCS image_io.cc
  DEPS opencv_core absl::status absl::statusor
  PRIVATE_DEPS dmask_util absl::strings ${CMAKE_DL_LIBS})
target_compile_definitions(dmask_codec PRIVATE DMASK_CODEC_MODULE_DIR="${DMASK_MODULE_DIR}")
# Whatever links the codec runs with its module built.
add_dependencies(dmask_codec dmask_opencv_codecs)
