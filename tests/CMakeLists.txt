include(GoogleTest)
dmask_add_library(dmask_test_support SRCS support/test_support.cc DEPS dmask_renderer)
add_subdirectory(util)
add_subdirectory(renderer)
add_subdirectory(cache)
add_subdirectory(index)
add_subdirectory(cli)
add_test(NAME clang_format COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/lint.sh
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
