dmask_add_library(dmask_util
  SRCS args.cc file.cc flags.cc hash.cc parallel.cc progress.cc strings.cc
  DEPS absl::status absl::statusor absl::strings
  PRIVATE_DEPS PkgConfig::XXHASH Threads::Threads)
