// osteon::sample: the sample manifest (schema "osteon.sample/1"), the input of `osteon run`:
// who the bone belongs to, its scan passes, landmarks and caliper readings, the pipeline
// parameters and the pass/fail tolerances. docs/sample.md documents every key and
// docs/sample.schema.json is its JSON Schema.
//
// Paths in a manifest are relative to the manifest's folder (absolute ones are kept). Unknown
// keys, wrong types and values out of range are errors naming the manifest and the JSON
// pointer of the bad value ("sample.json: /bone/side: must be 'L' or 'R'"); a listed file that
// does not exist is an error naming it.
#pragma once

#include <Eigen/Geometry>

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "osteon/recon/parameters.h"

namespace osteon::sample {

/// The manifest schema this library reads.
inline constexpr const char* kManifestSchema = "osteon.sample/1";

struct Subject {
  std::optional<std::string> id;
  std::optional<double> age_at_death;  ///< years, >= 0
  std::optional<std::string> sex;      ///< "F", "M" or "U"
  std::optional<std::string> origin;   ///< geographic origin, free text
};

struct BoneInfo {
  std::string name;  ///< e.g. "tibia" (free text; femur, tibia and humerus get the measurement catalog)
  std::string side;  ///< "L" or "R"
};

/// A file named by the manifest.
struct ManifestFile {
  std::string path;  ///< as written in the manifest
  std::string open;  ///< the path to open: the manifest's folder joined with `path`
};

/// Pass/fail limits; each one given becomes a check in the report.
struct Tolerances {
  std::optional<double> mean_error_mm;             ///< scan-to-surface mean |d|, finest level [mm]
  std::optional<double> p95_error_mm;              ///< scan-to-surface P95 |d|, finest level [mm]
  std::optional<double> max_unsupported_share;     ///< Poisson unsupported area share, in [0, 1]
  std::optional<double> max_lod_deviation_p95_mm;  ///< P95 deviation of every LOD from the Poisson mesh [mm]
  std::optional<double> min_coverage;              ///< coverage share at the first coverage radius, finest level
};

/// How the report's statistics are taken (the "metrics" object of the manifest).
struct MetricsSettings {
  std::vector<double> coverage_radii_mm = {0.5, 1.0};  ///< each > 0
  std::vector<double> within_mm = {0.05, 0.1, 0.25, 0.5, 1.0};  ///< "share within" tolerances, each > 0
  double sample_spacing_mm = 0.25;  ///< surface sampling of surface-to-scan and LOD deviation, > 0
  /// Distances beyond this are excluded from the statistics and counted (reported) [mm]; > 0.
  std::optional<double> cut_off_mm;
  int histogram_bins = 40;  ///< in [2, 1000]
  double section_level = 0.5;  ///< level of the midshaft section, in (0, 1)
};

struct Manifest {
  std::string path;    ///< as given to read_manifest
  std::string sha256;  ///< of the manifest's bytes
  std::string id;
  Subject subject;
  BoneInfo bone;
  std::vector<ManifestFile> scans;      ///< at least one; pass 1 is the frame of every output
  std::vector<ManifestFile> landmarks;  ///< empty, or one per scan
  /// Empty, or one per pass after the first: first_from_pass (x_pass1 = T x_pass) [mm], given
  /// inline as a 4x4 row-major matrix.
  std::vector<Eigen::Isometry3d> initial_poses;
  std::optional<ManifestFile> caliper;
  /// A Goldman-layout CSV (morpho/reference_population.h) in which every catalog measurement is
  /// placed as a z-score and percentile of the subject's sex (both when unknown) and the bone's side.
  std::optional<ManifestFile> reference_population;
  /// The sample's labels (landmarks, regions, lines; schema "osteon.labels/1", morpho/labels.h),
  /// transferred onto the Poisson mesh and every level of detail for per-region statistics.
  std::optional<ManifestFile> labels;
  /// How the labels are placed on the reconstruction (key "labels_placement"):
  /// "target_pose" (default): bone frame -> pass 1 by the Poisson mesh's own canonical pose, the
  /// same placement for every level (labels anchored on a mesh in another frame, e.g. the true
  /// mesh the scans were simulated from); "sample_frame": by the labels' world_from_bone (labels
  /// anchored on a surface in pass 1's frame).
  std::string labels_placement = "target_pose";
  /// The effective pipeline parameters: defaults, then the manifest's "parameters", then its
  /// "levels_of_detail".
  recon::ParameterSettings parameters;
  std::vector<std::string> levels_of_detail;  ///< as written ("1:0.1"), or from the parameters
  Tolerances tolerances;
  MetricsSettings metrics;
};

/// Parses manifest text; `path` names it in messages and gives the folder paths are relative
/// to. Throws FileError(path, pointer, problem) for bad JSON, unknown keys, wrong types, values
/// out of range, and FileError(file, "", ...) for a listed file that does not exist.
Manifest parse_manifest(std::string_view text, const std::string& path);
/// Reads and parses the manifest at `path` (FileError when it cannot be read).
Manifest read_manifest(const std::string& path);

/// The manifest's top-level keys (for the docs and the schema test).
const std::vector<std::string>& manifest_keys();

}  // namespace osteon::sample
