# osteon_sample: one bone sample end to end (issue 6, `osteon run`): the sample manifest, the
# pipeline, the metrics of every level, morphometrics, agreement, and every output file.
# nlohmann_json stays inside the .cpp files.
osteon_add_library(sample
  SOURCES
    src/manifest.cpp
    src/run.cpp
    src/stats.cpp
  PUBLIC_DEPS osteon::core osteon::recon
  PRIVATE_DEPS osteon::metrics osteon::morpho osteon::agreement osteon::report nlohmann_json::nlohmann_json)
