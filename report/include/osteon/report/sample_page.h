// osteon::report: the comparison report of one bone sample (report.html), drawn from the
// report.json that `osteon run` writes (schema "osteon.report/1", docs/report.schema.json) and,
// for the images, the finest level's mesh with its per-vertex `signed_error_mm` field
// (error_map.ply).
//
// The page draws the numbers of report.json; it computes none (docs/report.md, "Sample page",
// says which field every number comes from). A failed run (status "failed") is shown as such at
// the top, with its stage and error, and every part that report.json still holds is drawn.
// nlohmann_json stays inside src/sample_page.cpp.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "osteon/core/mesh.h"

namespace osteon::report {

/// The report.json schema this page reads.
inline constexpr const char* kReportSchema = "osteon.report/1";

struct SamplePageOptions {
  /// Name of the report.json in error messages ("DIR/report.json"): FileError(source_name, ...).
  std::string source_name = "report.json";
  /// Size of each rendered view [px], 1..2048 each; the bounding sphere spans the shorter side.
  /// The four side views are then cropped to the rectangle that holds the bone in any of them,
  /// the two end views to theirs (one scale for all six): a tibia at 640 × 480 gives side views
  /// of about 140 × 440 px.
  int image_width_px = 640, image_height_px = 480;
  /// Rays per pixel along each axis (RenderOptions::samples_per_axis).
  int samples_per_axis = 2;
  /// Name of the mesh file shown with the images ("error_map.ply").
  std::string error_map_name = "error_map.ply";
};

/// The whole page, UTF-8, self-contained (report/html.h). `error_map` is the finest level's
/// mesh with the vertex field `signed_error_mm` (NaN = no data), or nullptr for a page without
/// images. Throws FileError(options.source_name, ...) when the text is not JSON, its `schema` is
/// not kReportSchema, or a field has the wrong type (the message gives its JSON pointer);
/// InvalidInput for options out of range.
std::string sample_page_html(std::string_view report_json_text, const TriMesh* error_map,
                             const SamplePageOptions& options = {});

/// Reads `report_json_path` and (unless `error_map_ply_path` is empty) the error-map mesh, and
/// writes the page to `out_html_path` atomically. Throws FileError naming the file that cannot be
/// read, is malformed or has the wrong schema. `options` gives the image size (its source_name and
/// error_map_name are replaced by the paths given).
void write_sample_page(const std::string& report_json_path, const std::string& error_map_ply_path,
                       const std::string& out_html_path, const SamplePageOptions& options = {});

/// The collection report: one row per sample, summary statistics across the set.
///
/// `report_json_texts[i]` is the report.json of sample i, `names[i]` its name in the tables and
/// in error messages (e.g. "out/VHF-tibia/report.json"). Columns: name, sample id, subject (id),
/// age at death [years], sex, origin (empty when not recorded), bone, side, status, the finest
/// level's scan-to-surface mean / P95 / max [mm], coverage at each radius found in any sample
/// [share], unsupported-surface share, the finest level's volume [mm³] and area [mm²], and every
/// measurement (by name and unit, in order of first appearance).
/// A value a sample lacks (a failed run) is empty. Summary rows per numeric column: n (samples
/// with a value), mean, SD (n − 1; empty for n < 2), min, max.
struct CollectionTable {
  std::vector<std::string> header;
  std::vector<bool> numeric;                    ///< per column
  std::vector<std::vector<std::string>> rows;   ///< one per sample; numbers in shortest round-trip form
  /// Rows "n", "mean", "sd", "min", "max" (first cell the statistic's name, non-numeric cells empty).
  std::vector<std::vector<std::string>> summary;
};
/// Throws FileError(names[i], ...) as sample_page_html does; InvalidInput when the two vectors
/// differ in length or are empty.
CollectionTable collection_table(const std::vector<std::string>& report_json_texts,
                                 const std::vector<std::string>& names);
/// The table as CSV (RFC 4180, header first, then the sample rows, then the summary rows whose
/// first cell is "n", "mean", "sd", "min", "max"; LF line ends).
std::string collection_csv(const std::vector<std::string>& report_json_texts, const std::vector<std::string>& names);
/// The collection page: the per-sample table, the summary table and a chart of the finest
/// level's error per sample.
std::string collection_page_html(const std::vector<std::string>& report_json_texts,
                                 const std::vector<std::string>& names);
/// Reads every report.json (FileError naming the one that cannot be read or is malformed) and
/// writes `out_dir`/collection.html and `out_dir`/collection.csv atomically (creating out_dir).
/// `names` are the paths given.
void write_collection(const std::vector<std::string>& report_json_paths, const std::string& out_dir);

}  // namespace osteon::report
