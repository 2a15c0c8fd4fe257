# Small helpers so that every module folder declares its targets the same way.

# Warnings are errors for dmask's own code; third-party headers come in as
# SYSTEM includes through their imported targets.
set(DMASK_WARNINGS -Wall -Wextra -Wpedantic -Werror -Wno-unused-parameter)

# dmask_add_library(NAME SRCS a.cc b.cc DEPS x y PRIVATE_DEPS z): DEPS are what
# the library's headers include (its users compile against them too),
# PRIVATE_DEPS what only its sources use (linked, but their include paths and
# definitions stay inside). The repository root is every library's include
# path (`#include "module/file.h"`), passed on to whatever links it.
function(dmask_add_library NAME)
  cmake_parse_arguments(ARG "" "" "SRCS;DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(${NAME} STATIC ${ARG_SRCS})
  target_compile_options(${NAME} PRIVATE ${DMASK_WARNINGS})
  target_link_libraries(${NAME} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  target_include_directories(${NAME} PUBLIC ${PROJECT_SOURCE_DIR})
endfunction()

# dmask_add_executable(NAME SRCS ... DEPS ...)
function(dmask_add_executable NAME)
  cmake_parse_arguments(ARG "" "" "SRCS;DEPS" ${ARGN})
  add_executable(${NAME} ${ARG_SRCS})
  target_compile_options(${NAME} PRIVATE ${DMASK_WARNINGS})
  target_link_libraries(${NAME} PRIVATE ${ARG_DEPS})
endfunction()

# dmask_add_test(NAME SRCS ... DEPS ... [LABELS ...] [PROPERTIES key value ...]):
# one GoogleTest binary,
# each of its tests registered with ctest. The tests are listed when ctest
# starts, not at the end of the build: listing starts the binary (libtorch's
# static initialisation and hundreds of shared libraries), which took over a
# minute on a 2-core machine busy compiling, and a timeout there failed the
# build.
function(dmask_add_test NAME)
  cmake_parse_arguments(ARG "" "" "SRCS;DEPS;LABELS;PROPERTIES" ${ARGN})
  add_executable(${NAME} ${ARG_SRCS})
  target_compile_options(${NAME} PRIVATE ${DMASK_WARNINGS})
  target_link_libraries(${NAME} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gmock GTest::gtest_main)
  # An empty value would be dropped and shift the pairs after it (LABELS
  # "" once made ENVIRONMENT a label and lost the variable).
  set(properties ENVIRONMENT "DMASK_BINARY=$<TARGET_FILE:dmask>" ${ARG_PROPERTIES})
  if(ARG_LABELS)
    list(APPEND properties LABELS "${ARG_LABELS}")
  endif()
  gtest_discover_tests(${NAME}
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
    PROPERTIES ${properties}
    DISCOVERY_MODE PRE_TEST
    DISCOVERY_TIMEOUT 300)
endfunction()
