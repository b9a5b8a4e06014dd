# Benchmarks (Google Benchmark 1.7.1, Debian libbenchmark-dev); built only with
# -DOSTEON_BUILD_BENCHMARKS=ON. Run them from a Release build, e.g.
#   cmake -S . -B build-bench -G Ninja -DCMAKE_BUILD_TYPE=Release -DOSTEON_BUILD_BENCHMARKS=ON
#   ninja -C build-bench -j2 osteon_benchmarks
find_package(benchmark REQUIRED)

# Every benchmark executable builds under this umbrella target.
add_custom_target(osteon_benchmarks)

# osteon_add_benchmark(NAME SOURCES ... DEPS ...): one Google Benchmark executable.
function(osteon_add_benchmark name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_include_directories(${name} PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
  target_link_libraries(${name} PRIVATE osteon_options osteon_warnings ${ARG_DEPS} benchmark::benchmark)
  add_dependencies(osteon_benchmarks ${name})
endfunction()

osteon_add_benchmark(osteon_ply_bench SOURCES ply_bench.cpp DEPS osteon::core)

# Not a Google benchmark: generates the scan and times reads for ply_vs_open3d.sh.
add_executable(osteon_ply_read_timer ply_read_timer.cpp)
target_include_directories(osteon_ply_read_timer PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
target_link_libraries(osteon_ply_read_timer PRIVATE osteon_options osteon_warnings osteon::core)
add_dependencies(osteon_benchmarks osteon_ply_read_timer)

# Point-to-surface distance: SurfaceIndex build/query throughput (Google Benchmark) ...
osteon_add_benchmark(osteon_distance_bench SOURCES distance_bench.cpp DEPS osteon::metrics osteon::sim osteon::core)
# ... and the generator of the paper-scale case for distance_vs_open3d.sh (Loop subdivision by
# OpenMesh, synthetic scan); not a Google benchmark.
add_executable(osteon_distance_bench_data distance_bench_data.cpp)
target_link_libraries(osteon_distance_bench_data PRIVATE osteon_options osteon_warnings osteon::core
  OpenMeshCore OpenMeshTools)
add_dependencies(osteon_benchmarks osteon_distance_bench_data)
