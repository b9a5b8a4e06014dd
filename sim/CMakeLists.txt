# osteon_sim: analytic shapes with closed-form truth and the deterministic virtual laser scanner.
# Embree is confined to src/ray_caster.cpp; public headers include only Eigen and osteon/core.
osteon_add_library(sim
  SOURCES
    src/analytic_shapes.cpp
    src/ray_caster.cpp
    src/scan_files.cpp
    src/surface_geometry.cpp
    src/virtual_scanner.cpp
  PUBLIC_DEPS osteon::core
  PRIVATE_DEPS osteon::embree_device embree TBB::tbb nlohmann_json::nlohmann_json)
