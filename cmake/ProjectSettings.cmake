# Build policy shared by every osteon target (linked PRIVATE through osteon_options).
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  # CGAL- and Eigen-heavy code is unbearably slow in Debug.
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
  set(CMAKE_C_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

add_library(osteon_options INTERFACE)
target_compile_features(osteon_options INTERFACE cxx_std_17)
# Never -march=native: PCL and Eigen must see identical SIMD flags everywhere.

add_library(osteon_warnings INTERFACE)
target_compile_options(osteon_warnings INTERFACE
  $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra -Wpedantic -Wshadow>)

if(OSTEON_SANITIZE)
  string(REPLACE "," ";" _osteon_san_list "${OSTEON_SANITIZE}")
  add_compile_options(-fsanitize=${OSTEON_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${OSTEON_SANITIZE})
endif()

if(OSTEON_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "OSTEON_FUZZ=ON needs clang (configure with CXX=clang++ CC=clang)")
  endif()
  # Instrument the library code for coverage; the harnesses add -fsanitize=fuzzer.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

# Adds an osteon library folder target: osteon_<name> with alias osteon::<name>.
function(osteon_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(osteon_${name} STATIC ${ARG_SOURCES})
  add_library(osteon::${name} ALIAS osteon_${name})
  target_include_directories(osteon_${name} PUBLIC include PRIVATE src)
  target_link_libraries(osteon_${name}
    PUBLIC osteon_options ${ARG_PUBLIC_DEPS}
    PRIVATE osteon_warnings ${ARG_PRIVATE_DEPS})
endfunction()
