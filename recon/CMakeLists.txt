# osteon_recon: the reconstruction pipeline (issue 4). PCL only in src/detail/pcl_plane.cpp and pcl_fpfh.cpp,
# nanoflann only in src/detail/kd_tree.cpp, Ceres only in src/joint_align.cpp, CGAL only in src/remesh.cpp and
# src/smooth.cpp, Open3D only in src/detail/open3d_poisson.cpp; public headers include Eigen and osteon/core only.
# The PCL and Open3D files are built as two modules, dlopen'ed on first use (docs/core.md "Modules loaded on
# first use"): linked, they and core's PCL put 129 more shared libraries into every osteon process (0.2 s).
# PCL's sample_consensus module is not among the components the top level asks for.
find_package(PCL 1.13 REQUIRED COMPONENTS common sample_consensus features search kdtree)
add_library(osteon_recon_pcl_deps INTERFACE)
target_include_directories(osteon_recon_pcl_deps SYSTEM INTERFACE ${PCL_INCLUDE_DIRS})
target_link_libraries(osteon_recon_pcl_deps INTERFACE ${PCL_COMMON_LIBRARIES} ${PCL_SAMPLE_CONSENSUS_LIBRARIES}
                      ${PCL_FEATURES_LIBRARIES} ${PCL_SEARCH_LIBRARIES} ${PCL_KDTREE_LIBRARIES})
target_compile_definitions(osteon_recon_pcl_deps INTERFACE ${PCL_DEFINITIONS})

# Open3D (found in cmake/Dependencies.cmake) for Kazhdan's screened Poisson; its imported
# target's include directory (/usr/include) is SYSTEM, and it stays inside the module.
add_library(osteon_recon_open3d_deps INTERFACE)
target_link_libraries(osteon_recon_open3d_deps INTERFACE Open3D::Open3D)

osteon_add_library(recon
  SOURCES
    src/align.cpp
    src/clean.cpp
    src/coarse_align.cpp
    src/filter.cpp
    src/icp.cpp
    src/joint_align.cpp
    src/parameters.cpp
    src/pipeline.cpp
    src/poisson.cpp
    src/remesh.cpp
    src/smooth.cpp
    src/detail/icp_pairs.cpp
    src/detail/kd_tree.cpp
    src/detail/pcl_bridge.cpp
  PUBLIC_DEPS osteon::core
  PRIVATE_DEPS nanoflann::nanoflann TBB::tbb CGAL::CGAL nlohmann_json::nlohmann_json Ceres::ceres)

# The modules: PCL's FPFH and RANSAC (clean, coarse alignment), and Open3D's Poisson.
osteon_add_module(recon pcl
  SOURCES src/detail/pcl_fpfh.cpp src/detail/pcl_plane.cpp src/detail/pcl_module.cpp
  DEPS osteon_recon_pcl_deps
  DEFINE_IN src/detail/pcl_bridge.cpp
  DEFINE OSTEON_RECON_PCL_MODULE)
osteon_add_module(recon open3d
  SOURCES src/detail/open3d_poisson.cpp
  DEPS osteon_recon_open3d_deps
  DEFINE_IN src/poisson.cpp
  DEFINE OSTEON_RECON_OPEN3D_MODULE)

# smooth.cpp: CGAL's jet fits need its Eigen SVD (CGAL_EIGEN3_ENABLED; Eigen is a public dependency
# of osteon_core), and its Point_set_processing_3 loops run on TBB (CGAL_LINKED_WITH_TBB; TBB is
# linked above). Per file, so that remesh.cpp's CGAL configuration does not change.
set_source_files_properties(src/smooth.cpp PROPERTIES COMPILE_DEFINITIONS "CGAL_EIGEN3_ENABLED;CGAL_LINKED_WITH_TBB")
