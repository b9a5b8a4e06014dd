# osteon_report: the building blocks of the HTML report: inline SVG charts, an Embree ray
# caster for images of the bone, PNG/base64 and a self-contained page builder. Depends on core
# only (never on recon or metrics: emitters draw numbers, they never compute them). Embree and
# libpng stay inside src/render.cpp and src/png.cpp; nlohmann_json (report.json) inside
# src/sample_page.cpp.
osteon_add_library(report
  SOURCES
    src/svg_plot.cpp
    src/svg_canvas.cpp
    src/render.cpp
    src/png.cpp
    src/html.cpp
    src/sample_page.cpp
  PUBLIC_DEPS osteon::core
  PRIVATE_DEPS osteon::embree_device embree TBB::tbb PNG::PNG nlohmann_json::nlohmann_json)
