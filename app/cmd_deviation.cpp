// osteon deviation MESH REFERENCE: Metro-style deviation between two triangle meshes, area-weighted
// in both directions (a level of detail against the full-resolution model, or any two surfaces);
// docs/metrics.md "Mesh to mesh" and "On the command line".
#include "cli.h"
#include "json_fields.h"

#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/core/units.h"
#include "osteon/core/validate.h"
#include "osteon/metrics/mesh_deviation.h"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <tbb/global_control.h>
#include <tbb/info.h>

#include <chrono>
#include <cmath>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace osteon::cli {
namespace {


struct DeviationCommand {
  std::string mesh_path;
  std::string reference_path;
  InputOptions input;
  bool json = false;
  bool signed_distance = false;
  double spacing_mm = 0.25;  // metrics::SurfaceSamplingOptions default
  std::vector<double> tolerances_mm = {0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0};
  int threads = 0;  // 0: all cores
};

nlohmann::ordered_json number(const std::optional<double>& x) {
  return x && std::isfinite(*x) ? nlohmann::ordered_json(*x) : nlohmann::ordered_json(nullptr);
}

// A mesh argument: read, refused when it holds no faces, validated; the messages name the file.
TriMesh load_mesh(const std::string& path, const char* role, const ReadOptions& read, Diagnostics& diagnostics) {
  GeometryData data = read_geometry(path, read);
  if (data.mesh.n_faces() == 0) {
    throw FileError(path, "", "holds points only (" + std::to_string(data.mesh.n_vertices()) +
                                  " vertices, no faces), but osteon deviation needs a mesh as " + role);
  }
  validate(data.mesh, std::string("osteon deviation: ") + role + " '" + path + "'");
  diagnostics.insert(diagnostics.end(), data.diagnostics.begin(), data.diagnostics.end());
  if (auto unit = unit_diagnostic(bounding_box(data.mesh.V), path)) diagnostics.push_back(*unit);
  return std::move(data.mesh);
}

nlohmann::ordered_json side_json(const metrics::SurfaceDeviation& d, bool signed_distance) {
  const metrics::DistanceStatistics& st = d.statistics;
  const metrics::ValueSummary& s = st.summary;
  nlohmann::ordered_json j;
  j["samples"] = d.samples.size();
  j["max_subedge_mm"] = d.samples.max_subedge_mm;
  j["covering_radius_mm"] = d.samples.covering_radius_mm;
  add_distance_summary_mm(j, s);
  // Over every sample, zero-weight ones (on zero-area faces) included, unlike the summary.
  j["max_mm"] = d.max_mm;
  j["max_upper_bound_mm"] = d.max_upper_bound_mm;
  j["farthest_sample_mm"] =
      d.farthest_sample >= 0 ? vector_json(d.samples.P.row(d.farthest_sample).transpose()) : nullptr;
  nlohmann::ordered_json within = nlohmann::ordered_json::array();
  for (std::size_t k = 0; k < st.tolerances_mm.size(); ++k) {
    within.push_back({{"tolerance_mm", st.tolerances_mm[k]}, {"share", st.share_within[k]}});
  }
  j["share_within"] = within;
  j["mean_signed_mm"] = signed_distance ? number(st.mean_signed_mm) : nullptr;
  j["sd_signed_mm"] = signed_distance ? number(st.sd_signed_mm) : nullptr;
  j["sign_undefined"] = signed_distance ? nlohmann::ordered_json(d.n_sign_undefined) : nullptr;
  return j;
}

nlohmann::ordered_json mesh_json(const std::string& path, const TriMesh& mesh, const metrics::SurfaceDeviation& d) {
  return {{"path", path}, {"vertices", mesh.n_vertices()}, {"faces", mesh.n_faces()}, {"area_mm2", d.area_mm2}};
}

std::string side_line(const metrics::SurfaceDeviation& d, bool signed_distance) {
  const metrics::ValueSummary& s = d.statistics.summary;
  std::string line = "mean " + fixed(s.mean, 4) + "  RMS " + fixed(s.rms, 4) + "  P95 " + fixed(s.p95, 4) + "  max " +
                     fixed(d.max_mm, 4) + " mm";
  if (signed_distance) {
    const std::optional<double>& bias = d.statistics.mean_signed_mm;
    line += "  bias " + (bias ? fixed(*bias, 4) + " mm" : std::string("n/a"));
  }
  return line + "  (" + std::to_string(d.samples.size()) + " samples)";
}

void run_deviation(const DeviationCommand& c) {
  const auto start = Clock::now();
  const double cpu_start = process_cpu_s();
  if (c.threads < 0) throw InvalidInput("--threads must be >= 0 (0: all cores), got " + std::to_string(c.threads));
  std::optional<tbb::global_control> thread_limit;
  if (c.threads > 0) {
    thread_limit.emplace(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(c.threads));
  }
  if (!(c.spacing_mm > 0) || !std::isfinite(c.spacing_mm)) {
    throw InvalidInput("--spacing-mm must be finite and > 0 mm, got " + std::to_string(c.spacing_mm));
  }
  for (const double t : c.tolerances_mm) {
    if (!(t > 0)) throw InvalidInput("--tolerance-mm: every tolerance must be > 0 mm, got " + std::to_string(t));
  }
  const ReadOptions read = to_read_options(c.input);

  Diagnostics diagnostics;
  auto phase = Clock::now();
  const TriMesh mesh = load_mesh(c.mesh_path, "MESH", read, diagnostics);
  const double load_mesh_s = seconds_since(phase);
  phase = Clock::now();
  const TriMesh reference = load_mesh(c.reference_path, "REFERENCE", read, diagnostics);
  const double load_reference_s = seconds_since(phase);

  metrics::MeshDeviationOptions options;
  options.sampling.sample_spacing_mm = c.spacing_mm;
  options.signed_distance = c.signed_distance;
  options.statistics.tolerances_mm = c.tolerances_mm;
  options.statistics.histogram_bins = 1;  // not reported
  phase = Clock::now();
  const double cpu_loaded = process_cpu_s();
  metrics::MeshDeviationResult r;
  try {
    r = metrics::mesh_deviation(mesh, reference, options);
  } catch (const InvalidInput& e) {
    // Both meshes were validated above: what is left to refuse is the spacing (too many samples).
    throw InvalidInput("--spacing-mm " + fixed(c.spacing_mm, 6) + " mm on '" + c.mesh_path + "' and '" +
                       c.reference_path + "': " + e.what());
  }
  const double deviation_s = seconds_since(phase);
  const double cpu_measured = process_cpu_s();
  diagnostics.insert(diagnostics.end(), r.diagnostics.begin(), r.diagnostics.end());

  if (c.json) {
    nlohmann::ordered_json j;
    j["schema"] = "osteon.deviation/1";
    j["mesh"] = mesh_json(c.mesh_path, mesh, r.a_to_b);
    j["reference"] = mesh_json(c.reference_path, reference, r.b_to_a);
    j["unit"] = "mm";
    j["spacing_mm"] = c.spacing_mm;
    j["signed"] = c.signed_distance;
    j["mesh_to_reference"] = side_json(r.a_to_b, c.signed_distance);
    j["reference_to_mesh"] = side_json(r.b_to_a, c.signed_distance);
    j["hausdorff"] = {{"symmetric_mm", r.hausdorff_mm}, {"upper_bound_mm", r.hausdorff_upper_bound_mm}};
    j["both_ways"] = {{"mean_mm", r.mean_mm}, {"rms_mm", r.rms_mm}};
    j["timings_s"] = {{"load_mesh", load_mesh_s},
                      {"load_reference", load_reference_s},
                      {"deviation", deviation_s},
                      {"total", seconds_since(start)}};
    j["cpu_s"] = {{"load", cpu_loaded - cpu_start},
                  {"deviation", cpu_measured - cpu_loaded},
                  {"total", process_cpu_s() - cpu_start}};
    j["threads"] = c.threads > 0 ? c.threads : tbb::info::default_concurrency();
    nlohmann::ordered_json list = nlohmann::ordered_json::array();
    for (const Diagnostic& d : diagnostics) list.push_back({{"code", d.code}, {"message", d.message}});
    j["diagnostics"] = list;
    std::cout << j.dump(2) << '\n';
    return;
  }
  std::cout << c.mesh_path << " (" << mesh.n_faces() << " triangles, " << fixed(r.a_to_b.area_mm2, 1)
            << " mm^2) against " << c.reference_path << " (" << reference.n_faces() << " triangles, "
            << fixed(r.b_to_a.area_mm2, 1) << " mm^2), samples " << fixed(c.spacing_mm, 3) << " mm apart\n";
  std::cout << "  mesh to reference   " << side_line(r.a_to_b, c.signed_distance) << '\n';
  std::cout << "  reference to mesh   " << side_line(r.b_to_a, c.signed_distance) << '\n';
  std::cout << "  Hausdorff           " << fixed(r.hausdorff_mm, 4) << " to " << fixed(r.hausdorff_upper_bound_mm, 4)
            << " mm;  both ways mean " << fixed(r.mean_mm, 4) << "  RMS " << fixed(r.rms_mm, 4) << " mm\n";
  std::cout << "  within (each way)  ";
  const metrics::DistanceStatistics& ab = r.a_to_b.statistics;
  const metrics::DistanceStatistics& ba = r.b_to_a.statistics;
  for (std::size_t k = 0; k < ab.tolerances_mm.size(); ++k) {
    std::cout << (k ? "  " : " ") << fixed(ab.tolerances_mm[k], 3) << " mm: " << fixed(100 * ab.share_within[k], 1)
              << "/" << fixed(100 * ba.share_within[k], 1) << "%";
  }
  std::cout << '\n';
  std::cout << "  time                load " << fixed(load_mesh_s + load_reference_s, 2) << " s, deviation "
            << fixed(deviation_s, 2) << " s, total " << fixed(seconds_since(start), 2) << " s\n";
  for (const Diagnostic& d : diagnostics) print_warning(d.message);
}

}  // namespace

void add_deviation(CLI::App& app) {
  auto c = std::make_shared<DeviationCommand>();
  CLI::App* command = app.add_subcommand(
      "deviation", "Mesh-to-mesh deviation (Metro): sample each surface, exact distance of every sample to the "
                   "other mesh, area-weighted statistics both ways and the symmetric Hausdorff distance with its "
                   "sampling bound; e.g. a level of detail against the full-resolution mesh");
  command->add_option("mesh", c->mesh_path, "Triangle mesh to assess (PLY, OBJ, STL, OFF)")
      ->required()
      ->check(CLI::ExistingFile);
  command->add_option("reference", c->reference_path, "Reference triangle mesh (PLY, OBJ, STL, OFF)")
      ->required()
      ->check(CLI::ExistingFile);
  add_input_options(*command, c->input);
  command->add_flag("--json", c->json, "Print one JSON object (schema osteon.deviation/1) instead of text");
  command->add_option("--spacing-mm", c->spacing_mm,
                      "Sample spacing on each surface [mm], > 0; the Hausdorff bound is at most spacing/sqrt(3) "
                      "above the sampled maximum")
      ->capture_default_str();
  command->add_option("--tolerance-mm", c->tolerances_mm, "Tolerances for 'share within' [mm], > 0")
      ->capture_default_str();
  command->add_flag("--signed", c->signed_distance,
                    "Also signed distances: positive where a sample lies outside the other mesh (bias = mean)");
  command->add_option("--threads", c->threads, "Worker threads (0: all cores)")->capture_default_str();
  command->callback([c] { run_deviation(*c); });
}

}  // namespace osteon::cli
