# The osteon command-line tool: one cmd_<name>.cpp per subcommand, main.cpp maps errors to exit codes.
string(REPLACE ";" "\\n" OSTEON_DEP_VERSIONS_TEXT "${OSTEON_DEP_VERSIONS}")
configure_file(build_info.h.in "${CMAKE_CURRENT_BINARY_DIR}/generated/build_info.h" @ONLY)

add_executable(osteon
  main.cpp
  cli_common.cpp
  cli_provenance.cpp
  json_fields.cpp
  cmd_align.cpp
  cmd_clean.cpp
  cmd_convert.cpp
  cmd_deviation.cpp
  cmd_distance.cpp
  cmd_info.cpp
  cmd_measure.cpp
  cmd_poisson.cpp
  cmd_recon.cpp
  cmd_remesh.cpp
  cmd_report.cpp
  cmd_run.cpp
  cmd_morpho.cpp
  cmd_morpho_agree.cpp
  cmd_morpho_gpa.cpp
  cmd_morpho_labels.cpp
  cmd_morpho_landmarks.cpp
  cmd_morpho_measure.cpp
  cmd_morpho_pose.cpp
  cmd_morpho_skeleton.cpp
  cmd_scan_sim.cpp)
target_include_directories(osteon PRIVATE "${CMAKE_CURRENT_BINARY_DIR}/generated" .)
target_link_libraries(osteon PRIVATE
  osteon_options osteon_warnings
  osteon::core
  osteon::agreement
  osteon::metrics
  osteon::morpho
  osteon::recon
  osteon::report
  osteon::sample
  osteon::sim
  CLI11::CLI11 nlohmann_json::nlohmann_json TBB::tbb)
