# osteon_core: geometry types, validation, topology, deterministic RNG, errors and file formats.
osteon_add_library(core
  SOURCES
    src/atomic_file.cpp
    src/csv.cpp
    src/error.cpp
    src/hash.cpp
    src/io.cpp
    src/landmarks.cpp
    src/lazy_module.cpp
    src/memory.cpp
    src/mesh.cpp
    src/obj_io.cpp
    src/off_io.cpp
    src/pcd_bridge.cpp
    src/ply_reader.cpp
    src/ply_writer.cpp
    src/range_grid.cpp
    src/stl_io.cpp
    src/text_cursor.cpp
    src/topology.cpp
    src/units.cpp
    src/validate.cpp
    src/xyz_io.cpp
  PUBLIC_DEPS Eigen3::Eigen
  # TBB: the PLY reader and writer fill fixed-size records in parallel (ply_reader.cpp).
  # dlopen (lazy_module.cpp): in libc since glibc 2.34, CMAKE_DL_LIBS elsewhere.
  PRIVATE_DEPS OpenSSL::Crypto TBB::tbb ${CMAKE_DL_LIBS})

# PCL only for PCD, and only inside the module osteon_core_pcd (src/pcd_module.cpp), which
# src/pcd_bridge.cpp loads on the first PCD read or write: PCL's 68 shared libraries cost every
# other process 0.07 s at start-up.
osteon_add_module(core pcd
  SOURCES src/pcd_module.cpp
  DEPS osteon_pcl
  DEFINE_IN src/pcd_bridge.cpp
  DEFINE OSTEON_CORE_PCD_MODULE)
