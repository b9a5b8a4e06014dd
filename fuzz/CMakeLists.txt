# libFuzzer harnesses, one per reader (configure with CC=clang CXX=clang++ -DOSTEON_FUZZ=ON;
# scripts/fuzz does it). The library code is instrumented by OSTEON_FUZZ in ProjectSettings.cmake.
foreach(format ply obj stl off xyz pcd)
  add_executable(fuzz_read_${format} fuzz_read.cpp)
  target_compile_definitions(fuzz_read_${format} PRIVATE OSTEON_FUZZ_FORMAT="${format}")
  target_compile_options(fuzz_read_${format} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_read_${format} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(fuzz_read_${format} PRIVATE osteon_options osteon::core)
endforeach()
