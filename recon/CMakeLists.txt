# osteon_recon: the reconstruction pipeline (issue 4). PCL only in src/detail/pcl_plane.cpp,
# nanoflann only in src/detail/kd_tree.cpp; public headers include Eigen and osteon/core only.
# PCL's sample_consensus module is not among the components the top level asks for.
find_package(PCL 1.13 REQUIRED COMPONENTS common sample_consensus)
add_library(osteon_recon_pcl INTERFACE)
target_include_directories(osteon_recon_pcl SYSTEM INTERFACE ${PCL_INCLUDE_DIRS})
target_link_libraries(osteon_recon_pcl INTERFACE ${PCL_COMMON_LIBRARIES} ${PCL_SAMPLE_CONSENSUS_LIBRARIES})
target_compile_definitions(osteon_recon_pcl INTERFACE ${PCL_DEFINITIONS})

osteon_add_library(recon
  SOURCES
    src/align.cpp
    src/clean.cpp
    src/filter.cpp
    src/icp.cpp
    src/detail/kd_tree.cpp
    src/detail/pcl_plane.cpp
  PUBLIC_DEPS osteon::core
  PRIVATE_DEPS osteon_recon_pcl nanoflann::nanoflann TBB::tbb)
