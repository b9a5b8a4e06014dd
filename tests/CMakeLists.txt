# One test executable per library (link time on 2 cores), discovered by ctest.
find_package(GTest REQUIRED)
include(GoogleTest)

# Where tests find bundled fixtures and the shared data folder (tests skip when it is absent).
set(OSTEON_FIXTURES_DIR "${PROJECT_SOURCE_DIR}/fixtures")
get_filename_component(OSTEON_SHARED_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data" ABSOLUTE)

function(osteon_add_test_executable name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_include_directories(${name} PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}/support")
  target_link_libraries(${name} PRIVATE osteon_options osteon_warnings ${ARG_DEPS} GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    OSTEON_FIXTURES_DIR="${OSTEON_FIXTURES_DIR}"
    OSTEON_SHARED_DATA_DIR="${OSTEON_SHARED_DATA_DIR}"
    OSTEON_CLI_PATH="$<TARGET_FILE:osteon>")
  gtest_discover_tests(${name} DISCOVERY_MODE PRE_TEST
    WORKING_DIRECTORY "${CMAKE_CURRENT_BINARY_DIR}")
endfunction()

osteon_add_test_executable(osteon_core_tests
  SOURCES
    core/bad_file_test.cpp
    core/error_test.cpp
    core/hash_test.cpp
    core/io_test.cpp
    core/lazy_module_test.cpp
    core/obj_test.cpp
    core/off_test.cpp
    core/pcd_test.cpp
    core/ply_test.cpp
    core/range_grid_test.cpp
    core/rng_test.cpp
    core/stl_test.cpp
    core/topology_test.cpp
    core/validate_test.cpp
    core/mesh_test.cpp
    core/xyz_test.cpp
  DEPS osteon::core)

# Analytic shapes and the virtual scanner (its CLI test runs the osteon executable).
osteon_add_test_executable(osteon_sim_tests
  SOURCES
    sim/analytic_shapes_test.cpp
    sim/virtual_scanner_test.cpp
  DEPS osteon::sim osteon::core TBB::tbb nlohmann_json::nlohmann_json)
add_dependencies(osteon_sim_tests osteon)

# The command-line tool, run as a user would run it.
osteon_add_test_executable(osteon_cli_tests
  SOURCES
    app/cli_test.cpp
    app/cli_align_test.cpp
    app/cli_clean_test.cpp
    app/cli_distance_test.cpp
    app/cli_deviation_test.cpp
    app/cli_measure_test.cpp
    app/cli_poisson_test.cpp
    app/cli_recon_test.cpp
    app/cli_remesh_test.cpp
    app/cli_startup_test.cpp
  DEPS osteon::core osteon::sim nlohmann_json::nlohmann_json)
add_dependencies(osteon_cli_tests osteon)

# The reconstruction pipeline, on virtual scanner passes of the bundled bones.
osteon_add_test_executable(osteon_recon_tests
  SOURCES
    recon/align_test.cpp
    recon/clean_test.cpp
    recon/coarse_align_test.cpp
    recon/filter_test.cpp
    recon/icp_test.cpp
    recon/joint_align_test.cpp
    recon/poisson_test.cpp
    recon/pipeline_test.cpp
    recon/remesh_test.cpp
    recon/smooth_test.cpp
  # metrics only as the oracle of remesh_test.cpp (Metro deviation); recon never links it.
  DEPS osteon::recon osteon::metrics osteon::sim osteon::core TBB::tbb)

# One bone sample end to end (osteon run): manifests, run_sample on an analytic ellipsoid, the
# report schema, and `osteon run` on the demo fixture.
osteon_add_test_executable(osteon_sample_tests
  SOURCES
    sample/manifest_test.cpp
    sample/run_test.cpp
    sample/cli_run_test.cpp
  DEPS osteon::sample osteon::metrics osteon::morpho osteon::report osteon::sim osteon::core nlohmann_json::nlohmann_json)
add_dependencies(osteon_sample_tests osteon)
# The report fixtures against docs/report.schema.json (python3-jsonschema; skipped without it).
find_program(OSTEON_PYTHON3 python3)
if(OSTEON_PYTHON3)
  file(GLOB OSTEON_REPORT_FIXTURES ${PROJECT_SOURCE_DIR}/fixtures/report/*.json)
  add_test(NAME report_fixtures_match_schema
    COMMAND ${OSTEON_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/sample/validate_report_schema.py
            ${PROJECT_SOURCE_DIR}/docs/report.schema.json ${OSTEON_REPORT_FIXTURES})
  set_tests_properties(report_fixtures_match_schema PROPERTIES SKIP_RETURN_CODE 77)
endif()

# Public headers stay light (STYLE.md B12).
add_test(NAME header_hygiene
  COMMAND ${CMAKE_COMMAND} -DROOT=${PROJECT_SOURCE_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/header_hygiene.cmake)

osteon_add_test_executable(osteon_metrics_tests
  SOURCES
    metrics/statistics_test.cpp
    metrics/mass_properties_test.cpp
    metrics/curvature_test.cpp
    metrics/mesh_quality_test.cpp
    metrics/sampling_test.cpp
    metrics/point_index_test.cpp
    metrics/coverage_test.cpp
    metrics/mesh_deviation_test.cpp
    metrics/surface_index_test.cpp
    metrics/distance_test.cpp
    metrics/regions_test.cpp
  DEPS osteon::metrics osteon::sim TBB::tbb)

# Agreement statistics (published worked examples), the agreement CSV, and `osteon morpho agree`.
osteon_add_test_executable(osteon_agreement_tests
  SOURCES
    agreement/statistics_test.cpp
    agreement/agreement_csv_test.cpp
    agreement/cli_agree_test.cpp
  DEPS osteon::agreement osteon::core nlohmann_json::nlohmann_json)
add_dependencies(osteon_agreement_tests osteon)

# Report building blocks: SVG charts, the Embree renderer, PNG/base64 and the HTML page.
osteon_add_test_executable(osteon_report_tests
  SOURCES
    report/svg_plot_test.cpp
    report/render_test.cpp
    report/png_test.cpp
    report/html_test.cpp
  DEPS osteon::report osteon::sim osteon::core TBB::tbb PNG::PNG)
# A sample page for the headless browser check (scripts/check-report-page).
add_executable(osteon_report_sample report/report_sample_main.cpp)
target_link_libraries(osteon_report_sample PRIVATE osteon_options osteon_warnings osteon::report osteon::core)
target_compile_definitions(osteon_report_sample PRIVATE OSTEON_FIXTURES_DIR="${OSTEON_FIXTURES_DIR}")
# The sample page and the collection report from report.json fixtures (fixtures/report/), and
# `osteon report` run as a user would (its own executable: only it needs the osteon binary).
osteon_add_test_executable(osteon_report_page_tests
  SOURCES
    report/sample_page_test.cpp
  DEPS osteon::report osteon::agreement osteon::sim osteon::core nlohmann_json::nlohmann_json)
osteon_add_test_executable(osteon_report_cli_tests
  SOURCES
    report/cli_report_test.cpp
  DEPS osteon::report osteon::sim osteon::core)
add_dependencies(osteon_report_cli_tests osteon)

# Morphometrics, one executable: landmark files; canonical pose and osteometric measurements
# (analytic shapes, VHF bones); the osteometric catalog and the Goldman reference population
# (real bones and Goldman.csv from ../shared/data; skipped without); labels that outlive a mesh
# (the canonical file, transfer onto meshes against closed forms, the round trip on the VHF tibia);
# Procrustes analysis and shape PCA (independent closed forms); the skeleton scene (VHF left leg;
# OBJ and PLY); and `osteon morpho landmarks/pose/measure/labels/gpa/skeleton` run as a user would
# (hence the osteon binary).
osteon_add_test_executable(osteon_morpho_tests
  SOURCES
    morpho/landmark_files_test.cpp
    morpho/landmarks_cli_test.cpp
    morpho/pose_test.cpp
    morpho/measurements_test.cpp
    morpho/cli_pose_measure_test.cpp
    morpho/catalog_test.cpp
    morpho/reference_population_test.cpp
    morpho/cli_catalog_test.cpp
    morpho/labels_test.cpp
    morpho/labels_cli_test.cpp
    morpho/procrustes_test.cpp
    morpho/skeleton_test.cpp
    morpho/cli_shape_test.cpp
  DEPS osteon::morpho osteon::metrics osteon::sim osteon::core nlohmann_json::nlohmann_json)
add_dependencies(osteon_morpho_tests osteon)
