# osteon_metrics: the oracle. Point-to-surface and surface-to-point error, level-of-detail
# deviation, mass properties, curvature and mesh quality. Depends on core only (never on recon:
# a bug shared by the pipeline and its validator would cancel out). Embree, nanoflann and CGAL
# stay inside src/ bridges.
osteon_add_library(metrics
  SOURCES
    src/statistics.cpp
    src/selection.cpp
    src/mass_properties.cpp
    src/curvature.cpp
    src/mesh_quality.cpp
    src/self_intersections.cpp
    src/surface_index.cpp
    src/distance.cpp
    src/surface_sampling.cpp
    src/point_index.cpp
    src/coverage.cpp
    src/mesh_deviation.cpp
  PUBLIC_DEPS osteon::core
  PRIVATE_DEPS osteon::embree_device embree TBB::tbb nanoflann::nanoflann CGAL::CGAL)
