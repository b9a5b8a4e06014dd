// osteon::sim: the files of a simulated scan (pass PLYs, truth PLYs, truth.json). docs/sim.md
// gives the schema. The landmark CSV reader is in osteon/core/landmarks.h.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "osteon/core/landmarks.h"
#include "osteon/core/mesh.h"
#include "osteon/sim/virtual_scanner.h"

namespace osteon::sim {

/// The truth of one pass as a point set (the pass frame): P = the noise-free hits (the normals
/// are those of the scan file, same order), and scalar fields label, surface, view, source_face, beam_offset_mm and
/// ray_id (ray ids are below 2^53, so exact as doubles).
PointCloud truth_point_cloud(const ScanPass& pass);

/// What the files record about the run besides the simulation itself.
struct ScanFilesOptions {
  std::string input_mesh_path;       ///< recorded in truth.json; never overwritten
  std::string input_unit = "mm";     ///< unit the input coordinates were given in (recorded)
  std::string landmarks_path;        ///< recorded in truth.json; never overwritten; may be empty
  std::string generator = "osteon";  ///< tool name and version, recorded in truth.json
};

struct ScanFiles {
  std::vector<std::string> scan_paths;   ///< DIR/pass1.ply, DIR/pass2.ply, ...
  std::vector<std::string> truth_paths;  ///< DIR/pass1_truth.ply, ...
  std::string truth_json_path;           ///< DIR/truth.json
};

/// The paths write_scan_files uses for n_passes passes in `dir` (nothing is touched).
ScanFiles scan_file_paths(const std::string& dir, int n_passes);

/// Throws InvalidInput if an output of write_scan_files(dir, ...) with n_passes passes would
/// replace the input mesh or landmark file named in `files` (same path, or the same file through
/// a link). Call it before the simulation to fail fast; write_scan_files calls it again.
void check_outputs_spare_inputs(const std::string& dir, int n_passes, const ScanFilesOptions& files);

/// The text of truth.json (schema "osteon.scan_sim.truth/1", fixed key order, see docs/sim.md).
/// It holds no timing and no thread count, so that one seed gives identical bytes on every run.
std::string scan_truth_json(const ScanSimResult& result, const ScanSimOptions& options,
                            const LandmarkSet& landmarks, const ScanFilesOptions& files);

/// Writes the pass scans (binary little-endian PLY with normals, no labels), the truth point
/// sets and truth.json into `dir` (created if missing), each file atomically.
/// Throws InvalidInput before writing anything if an output would replace the input mesh or
/// landmark file, FileError if `dir` is not a folder or a write fails.
ScanFiles write_scan_files(const std::string& dir, const ScanSimResult& result, const ScanSimOptions& options,
                           const LandmarkSet& landmarks, const ScanFilesOptions& files);

}  // namespace osteon::sim
