# Built only with -DDMASK_BUILD_FUZZERS=ON and clang (scripts/run_fuzzers.sh).
foreach(target mesh_import_fuzzer cache_reader_fuzzer)
  add_executable(${target} ${target}.cc)
  target_compile_options(${target} PRIVATE ${DMASK_WARNINGS})
  target_link_libraries(${target} PRIVATE dmask_cache dmask_renderer -fsanitize=fuzzer)
endforeach()
