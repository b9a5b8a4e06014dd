# osteon_morpho: morphometrics (issue 5): landmark types and the landmark files users already
# have (3D Slicer .mrk.json and .fcsv, TPS, CSV); later labels, measurements and poses.
# nlohmann-json only inside src/; public headers include Eigen, std and osteon/core only.
osteon_add_library(morpho
  SOURCES
    src/landmark.cpp
    src/landmark_files.cpp
    src/slicer_markups.cpp
    src/tps.cpp
    src/pose.cpp
    src/measurements.cpp
    src/sphere_fit.cpp
    src/catalog.cpp
    src/reference_population.cpp
    src/procrustes.cpp
    src/skeleton.cpp
    src/labels.cpp
    src/labels_transfer.cpp
  PUBLIC_DEPS osteon::core
  # metrics: mass properties decide whether a mesh bounds a volume (pose), SurfaceIndex projects
  # labels (exact closest points); Ceres: sphere fit.
  PRIVATE_DEPS nlohmann_json::nlohmann_json osteon::metrics Ceres::ceres)
