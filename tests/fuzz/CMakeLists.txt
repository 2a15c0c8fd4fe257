# Built only with -DDMASK_BUILD_FUZZERS=ON and clang (scripts/run_fuzzers.sh).
foreach(target mesh_import_fuzzer cache_reader_fuzzer)
  add_executable(${target} ${target}.cc)
  target_compile_options(${target} PRIVATE ${DMASK_WARNINGS})
  target_link_libraries(${target} PRIVATE dmask_cache dmask_renderer -fsanitize=fuzzer)
endforeach()
add_executable(mask_decode_fuzzer mask_decode_fuzzer.cc)
target_compile_options(mask_decode_fuzzer PRIVATE ${DMASK_WARNINGS})
target_link_libraries(mask_decode_fuzzer PRIVATE dmask_index -fsanitize=fuzzer)
