// osteon::sample: run one bone sample end to end (`osteon run`, docs/sample.md): the
// reconstruction pipeline (osteon/recon/pipeline.h), then for every level (the Poisson mesh,
// then each level of detail) the metrics of osteon::metrics, the morphometrics of
// osteon::morpho and, with caliper data, the agreement statistics of osteon::agreement; writes
// report.json (schema "osteon.report/1", docs/report.schema.json), the CSV tables, the meshes,
// cloud.ply, error_map.ply and provenance.json into one folder, each file atomically.
#pragma once

#include <functional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "osteon/sample/manifest.h"
#include "osteon/sample/stats.h"

namespace osteon::sample {

/// The report.json schema written.
inline constexpr const char* kReportSchema = "osteon.report/1";

struct RunOptions {
  std::string out_dir;  ///< created; outputs of an earlier run there are replaced
  /// Progress: the step starting ("clean pass 1", ..., "metrics poisson", "morphometrics",
  /// "done") and the share of the run finished, in [0, 1].
  std::function<void(std::string_view stage, double fraction)> progress;
  // Provenance (the caller knows how it was built and called).
  std::string osteon_version = "unknown";
  std::vector<std::pair<std::string, std::string>> library_versions;  ///< {"Eigen", "3.4.0"}, ...
  std::vector<std::string> command_line;  ///< argv
  std::string command;                    ///< argv as one shell command
  /// Write report.html with osteon::report::write_sample_page (false in library tests, which
  /// check the JSON).
  bool write_html = true;
  /// Redo everything. Otherwise, when out_dir holds the outputs of a run of the same manifest
  /// (SHA-256), with the same input files (SHA-256) and effective parameters, and its
  /// reconstruction files are intact (the SHA-256 provenance.json recorded), the reconstruction
  /// (cloud.ply, poisson.ply, every LOD and the stage summaries) is reused and only the metrics,
  /// morphometrics and reports are computed again.
  bool force = false;
};

struct RunSummary {
  std::string status;        ///< "ok" or "failed"
  std::string failed_stage;  ///< clean, align, outliers, poisson, remesh, metrics, morphometrics ("" when ok)
  std::string error;         ///< one line naming the sample, the file and the stage ("" when ok)
  std::string report_json_path;
  std::string error_map_path;  ///< "" when not written (a failure before the metrics)
  std::string html_path;       ///< "" when not written
  std::vector<std::string> outputs;  ///< file names written in out_dir, in order
  std::vector<std::string> warnings;  ///< the diagnostics of every stage (also in report.json)
  bool reused_reconstruction = false;  ///< the reconstruction of an earlier run in out_dir was reused
  double seconds = 0;
};

/// Runs `manifest` into options.out_dir. Bad manifests and options throw (InvalidInput,
/// FileError naming the manifest) before anything runs; a stage that fails does not throw: the
/// report says which, and the outputs of the stages before it are kept (status "failed").
/// Deterministic: the same manifest gives the same report.json apart from timings.
RunSummary run_sample(const Manifest& manifest, const RunOptions& options);

}  // namespace osteon::sample
