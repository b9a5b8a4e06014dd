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

# A part of library osteon_<owner> that is dlopen'ed on first use (osteon/core/lazy_module.h;
# docs/core.md "Modules loaded on first use"): MODULE library osteon_<owner>_<name>, file
# osteon_<owner>_<name>.so beside the osteon executable (build/app/). It exports only its
# extern "C" entry point and links none of osteon's static libraries (it uses their headers
# only), so that nothing of osteon exists twice in a process. The owner compiles the file's
# build-tree path in as <DEFINE> (for test binaries elsewhere) and depends on the module, so
# every target that links the owner gets the module built too.
function(osteon_add_module owner name)
  cmake_parse_arguments(ARG "" "DEFINE_IN;DEFINE" "SOURCES;DEPS" ${ARGN})
  set(target osteon_${owner}_${name})
  add_library(${target} MODULE ${ARG_SOURCES})
  set_target_properties(${target} PROPERTIES
    PREFIX ""
    CXX_VISIBILITY_PRESET hidden
    VISIBILITY_INLINES_HIDDEN ON
    LIBRARY_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/app")
  target_include_directories(${target} PRIVATE include src "${PROJECT_SOURCE_DIR}/core/include")
  target_link_libraries(${target} PRIVATE osteon_options osteon_warnings Eigen3::Eigen ${ARG_DEPS})
  # Unresolved symbols are link errors here, not dlopen errors at run time (not under
  # sanitizers: clang's runtime lives in the executable and resolves them at load).
  if(NOT OSTEON_SANITIZE AND NOT OSTEON_FUZZ)
    target_link_options(${target} PRIVATE "LINKER:--no-undefined")
  endif()
  add_dependencies(osteon_${owner} ${target})
  set_property(SOURCE ${ARG_DEFINE_IN} APPEND PROPERTY COMPILE_DEFINITIONS
    "${ARG_DEFINE}=\"$<TARGET_FILE:${target}>\"")
endfunction()
