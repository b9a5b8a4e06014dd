// osteon measure MESH [--json] [--curvature-out FILE.ply]: area, volume, centroid, inertia,
// curvature and mesh quality of one mesh (docs/metrics.md, "Measurements").
//
// A measurement that is not defined for a valid file (the volume of an open mesh) is reported
// as null with a reason, and the exit code stays 0: the file was read and measured. Exit code 1
// is for input that cannot be measured at all (unreadable file, no faces, NaN coordinates).
#include "cli.h"
#include "json_fields.h"

#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/core/units.h"
#include "osteon/core/validate.h"
#include "osteon/metrics/curvature.h"
#include "osteon/metrics/mass_properties.h"
#include "osteon/metrics/mesh_quality.h"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>

namespace osteon::cli {
namespace {

constexpr double kTwoPi = 6.28318530717958647692;

struct MeasureOptions {
  std::string path;
  InputOptions input;
  bool json = false;
  std::string curvature_out;
  bool self_intersections = true;
  std::int64_t max_listed_pairs = 100;
  double sliver_min_angle_deg = 10;
  double sliver_max_angle_deg = 160;
};

struct Measurements {
  metrics::MassProperties mass;
  metrics::CurvatureResult curvature;
  metrics::MeshQuality quality;
};

nlohmann::ordered_json null_or(bool defined, nlohmann::ordered_json value) {
  return defined ? std::move(value) : nlohmann::ordered_json(nullptr);
}

nlohmann::ordered_json curvature_json(const metrics::CurvatureResult& c) {
  nlohmann::ordered_json j;
  j["estimator"] =
      "Meyer, Desbrun, Schroeder & Barr 2003: cotangent mean-curvature normal and angle defect over the mixed "
      "Voronoi area; principal directions from a least-squares curvature tensor with Taubin 1995 edge weights";
  j["weights"] = "mixed_area_mm2";
  j["vertices_defined"] = c.n_defined;
  j["vertices_undefined"] = {{"boundary", c.n_boundary},
                             {"non_manifold", c.n_non_manifold},
                             {"inconsistent_orientation", c.n_inconsistent},
                             {"degenerate", c.n_degenerate},
                             {"isolated", c.n_isolated}};
  j["mean_curvature_per_mm"] = summary_json(c.mean_curvature_per_mm_summary);
  j["gaussian_curvature_per_mm2"] = summary_json(c.gaussian_curvature_per_mm2_summary);
  j["k1_per_mm"] = summary_json(c.k1_per_mm_summary);
  j["k2_per_mm"] = summary_json(c.k2_per_mm_summary);
  const bool any = c.n_defined > 0;
  j["defined_area_mm2"] = c.defined_area_mm2;
  j["total_gaussian_curvature_rad"] = null_or(any, c.total_gaussian_curvature);
  j["gauss_bonnet_characteristic"] = null_or(any, c.total_gaussian_curvature / kTwoPi);
  j["total_mean_curvature_mm"] = null_or(any, c.total_mean_curvature_mm);
  j["reason"] = any ? nlohmann::ordered_json(nullptr)
                    : nlohmann::ordered_json("curvature undefined at every vertex (no closed, manifold vertex star)");
  return j;
}

nlohmann::ordered_json quality_json(const metrics::MeshQuality& q, const MeasureOptions& options) {
  nlohmann::ordered_json j;
  j["faces_measured"] = q.n_faces_measured;
  nlohmann::ordered_json angles;
  angles["summary"] = summary_json(q.angles_deg);
  angles["histogram"] = {{"edges_deg", q.angle_histogram.edges_deg}, {"counts", q.angle_histogram.counts}};
  j["angles_deg"] = angles;
  j["min_angle_per_face_deg"] = summary_json(q.min_angle_deg);
  j["max_angle_per_face_deg"] = summary_json(q.max_angle_deg);
  j["aspect_ratio"] = {
      {"definition", "circumradius / (2 inradius), 1 for an equilateral triangle (Pebay & Baker 2003, radius ratio)"},
      {"summary", summary_json(q.radius_ratio)}};
  j["edge_altitude_ratio"] = {
      {"definition", "longest edge / shortest altitude, 2/sqrt(3) for an equilateral triangle "
                     "(CGAL PMP::face_aspect_ratio)"},
      {"summary", summary_json(q.edge_altitude_ratio)}};
  j["n_slivers"] = q.n_slivers;
  j["slivers"] = {{"needles", q.n_needles},
                  {"caps", q.n_caps},
                  {"zero_area", q.n_zero_area_faces},
                  {"min_angle_threshold_deg", q.sliver_min_angle_deg},
                  {"max_angle_threshold_deg", q.sliver_max_angle_deg}};
  j["edge_length_mm"] = summary_json(q.edge_length_mm);
  j["topology"] = topology_json(q.topology);
  nlohmann::ordered_json si;
  si["checked"] = q.self_intersections_checked;
  const bool checked = q.self_intersections_checked;
  si["method"] = "CGAL Polygon_mesh_processing::self_intersections, Surface_mesh, exact predicates (EPICK)";
  si["n_intersecting_pairs"] = null_or(checked, q.self_intersections.n_intersecting_pairs);
  si["n_faces_involved"] = null_or(checked, q.self_intersections.n_faces_involved);
  si["n_degenerate_faces_skipped"] = null_or(checked, q.self_intersections.n_degenerate_faces_skipped);
  nlohmann::ordered_json pairs = nlohmann::ordered_json::array();
  for (const auto& p : q.self_intersections.pairs) pairs.push_back({p[0], p[1]});
  si["pairs"] = pairs;
  si["max_listed_pairs"] = options.max_listed_pairs;
  si["reason"] = checked ? nlohmann::ordered_json(nullptr)
                         : nlohmann::ordered_json("not checked (--no-self-intersections)");
  j["self_intersections"] = si;
  j["reason"] = q.n_faces_measured > 0 ? nlohmann::ordered_json(nullptr)
                                       : nlohmann::ordered_json("no face with three distinct corners");
  return j;
}

nlohmann::ordered_json measure_json(const GeometryData& data, const ReadOptions& read, const MeasureOptions& options,
                                    const Measurements& m, const Diagnostics& diagnostics) {
  nlohmann::ordered_json j;
  j["schema"] = "osteon.measure/1";
  j["input"] = {{"path", data.info.path},
                {"format", to_string(data.info.format)},
                {"unit", options.input.unit},
                {"scale_to_mm", read.scale_to_mm},
                {"vertices", data.mesh.n_vertices()},
                {"faces", data.mesh.n_faces()}};
  const metrics::MassProperties& mass = m.mass;
  const bool defined = mass.volume.has_value();
  j["area_mm2"] = mass.area_mm2;
  j["volume_mm3"] = null_or(defined, defined ? mass.volume->volume_mm3 : 0.0);
  j["volume_status"] = to_string(mass.status);
  j["volume_reason"] = defined ? nlohmann::ordered_json(nullptr) : nlohmann::ordered_json(mass.reason);
  j["signed_volume_mm3"] =
      null_or(mass.signed_volume_mm3.has_value(), mass.signed_volume_mm3 ? *mass.signed_volume_mm3 : 0.0);
  if (defined) {
    const metrics::VolumeProperties& v = *mass.volume;
    j["centroid_mm"] = vector_json(v.centroid_mm);
    j["inertia_mm5"] = matrix_json(v.inertia_mm5);
    j["principal_moments_mm5"] = vector_json(v.principal_moments_mm5);
    // Unit column vectors: principal_axes[k] is the axis of principal_moments_mm5[k].
    nlohmann::ordered_json axes = nlohmann::ordered_json::array();
    for (int k = 0; k < 3; ++k) axes.push_back(vector_json(v.principal_axes.col(k)));
    j["principal_axes"] = axes;
    j["principal_axis_skewness"] = vector_json(v.axis_skewness);
  } else {
    for (const char* key : {"centroid_mm", "inertia_mm5", "principal_moments_mm5", "principal_axes",
                            "principal_axis_skewness"}) {
      j[key] = nullptr;
    }
  }
  j["reference_point_mm"] = vector_json(mass.reference_point_mm);
  j["curvature"] = curvature_json(m.curvature);
  j["quality"] = quality_json(m.quality, options);
  nlohmann::ordered_json list = nlohmann::ordered_json::array();
  for (const Diagnostic& d : diagnostics) list.push_back({{"code", d.code}, {"message", d.message}});
  j["diagnostics"] = list;
  return j;
}

std::string num(double x) {
  char text[64];
  std::snprintf(text, sizeof text, "%.6g", x);
  return text;
}

std::string count(std::int64_t n, const std::string& noun, const std::string& plural = "") {
  return std::to_string(n) + " " + (n == 1 ? noun : (plural.empty() ? noun + "s" : plural));
}

std::string topology_line(const MeshTopology& t) {
  // Not closed without a boundary edge: only non-manifold edges stand in the way.
  std::string s = t.is_closed ? "closed" : (t.n_boundary_edges > 0 ? "open" : "no boundary");
  if (t.n_boundary_edges > 0) {
    s += " (" + count(t.n_boundary_loops, "boundary loop") + ", " + count(t.n_boundary_edges, "boundary edge") + ")";
  }
  s += t.is_manifold ? ", manifold"
                     : ", NON-MANIFOLD (" + count(t.n_non_manifold_edges, "edge") + ", " +
                           count(t.n_non_manifold_vertices, "vertex", "vertices") + ")";
  s += t.is_oriented ? ", oriented" : ", NOT consistently oriented";
  s += ", " + count(t.n_components, "component");
  s += t.has_genus ? ", genus " + std::to_string(t.genus) : ", Euler characteristic " + std::to_string(t.euler_characteristic);
  if (t.n_duplicate_faces > 0) s += ", " + count(t.n_duplicate_faces, "duplicate face");
  if (t.n_degenerate_faces > 0) s += ", " + count(t.n_degenerate_faces, "degenerate face");
  return s;
}

std::string not_defined(const std::string& reason) {
  const std::string prefix = "volume undefined: ";
  return "n/a: " + (reason.rfind(prefix, 0) == 0 ? reason.substr(prefix.size()) : reason);
}

void print_human(const GeometryData& data, const Measurements& m, const Diagnostics& diagnostics) {
  const metrics::MassProperties& mass = m.mass;
  const metrics::CurvatureResult& c = m.curvature;
  const metrics::MeshQuality& q = m.quality;
  std::cout << data.info.path << ": " << data.mesh.n_vertices() << " vertices, " << data.mesh.n_faces()
            << " triangles (mm)\n";
  std::cout << "  area                " << num(mass.area_mm2) << " mm^2\n";
  if (mass.volume) {
    const metrics::VolumeProperties& v = *mass.volume;
    std::cout << "  volume              " << num(v.volume_mm3) << " mm^3\n";
    std::cout << "  centroid            " << num(v.centroid_mm.x()) << " " << num(v.centroid_mm.y()) << " "
              << num(v.centroid_mm.z()) << " mm\n";
    std::cout << "  principal moments   " << num(v.principal_moments_mm5[0]) << " " << num(v.principal_moments_mm5[1])
              << " " << num(v.principal_moments_mm5[2]) << " mm^5 (ascending; axes in --json)\n";
  } else {
    std::cout << "  volume              " << not_defined(mass.reason) << '\n';
  }
  if (c.n_defined > 0) {
    std::cout << "  curvature           median H " << num(c.mean_curvature_per_mm_summary.median) << " /mm, median K "
              << num(c.gaussian_curvature_per_mm2_summary.median) << " /mm^2, median k1 "
              << num(c.k1_per_mm_summary.median) << ", k2 " << num(c.k2_per_mm_summary.median) << " /mm ("
              << c.n_defined << " of " << data.mesh.n_vertices() << " vertices)\n";
  } else {
    std::cout << "  curvature           n/a: undefined at every vertex\n";
  }
  if (q.n_faces_measured > 0) {
    std::cout << "  angles              min " << num(q.angles_deg.min) << " deg, median " << num(q.angles_deg.median)
              << " deg, max " << num(q.angles_deg.max) << " deg\n";
    std::cout << "  slivers             " << q.n_slivers << " (angle < " << num(q.sliver_min_angle_deg) << " or > "
              << num(q.sliver_max_angle_deg) << " deg, or zero area)\n";
    if (q.radius_ratio.count > 0) {
      std::cout << "  aspect ratio        median " << num(q.radius_ratio.median) << ", max " << num(q.radius_ratio.max)
                << " (circumradius / 2 inradius)\n";
    }
    std::cout << "  edge length         median " << num(q.edge_length_mm.median) << " mm (" << num(q.edge_length_mm.min)
              << " to " << num(q.edge_length_mm.max) << " mm)\n";
  }
  std::cout << "  topology            " << topology_line(q.topology) << '\n';
  if (!q.self_intersections_checked) {
    std::cout << "  self-intersections  not checked\n";
  } else if (q.self_intersections.n_intersecting_pairs == 0) {
    std::cout << "  self-intersections  none\n";
  } else {
    std::cout << "  self-intersections  " << q.self_intersections.n_intersecting_pairs << " face pairs ("
              << q.self_intersections.n_faces_involved << " faces)\n";
  }
  for (const Diagnostic& d : diagnostics) std::cout << "  note: " << d.message << " [" << d.code << "]\n";
}

// Per-vertex curvature as PLY scalar fields (NaN where undefined, see curvature_status), on a
// copy of the input mesh with its own attributes kept.
void write_curvature(const std::string& path, const TriMesh& mesh, const metrics::CurvatureResult& c) {
  TriMesh out = mesh;
  Eigen::VectorXd status(mesh.n_vertices());
  for (Eigen::Index i = 0; i < status.size(); ++i) status[i] = static_cast<double>(c.status[static_cast<std::size_t>(i)]);
  ScalarFields fields = {{"mean_curvature_per_mm", c.mean_curvature_per_mm},
                         {"gaussian_curvature_per_mm2", c.gaussian_curvature_per_mm2},
                         {"k1_per_mm", c.k1_per_mm},
                         {"k2_per_mm", c.k2_per_mm},
                         {"mixed_area_mm2", c.mixed_area_mm2},
                         {"curvature_status", status}};
  const char* axis[3] = {"x", "y", "z"};
  for (int a = 0; a < 3; ++a) fields.push_back({std::string("k1_direction_") + axis[a], c.direction1.col(a)});
  for (int a = 0; a < 3; ++a) fields.push_back({std::string("k2_direction_") + axis[a], c.direction2.col(a)});
  // Measuring a file this command wrote replaces its fields instead of failing on duplicate names.
  out.scalars.erase(std::remove_if(out.scalars.begin(), out.scalars.end(),
                                   [&](const ScalarField& existing) {
                                     return std::any_of(fields.begin(), fields.end(), [&](const ScalarField& f) {
                                       return f.name == existing.name;
                                     });
                                   }),
                    out.scalars.end());
  for (ScalarField& f : fields) out.scalars.push_back(std::move(f));
  WriteOptions write;
  write.format = FileFormat::Ply;
  write.comments = {"osteon measure: per-vertex curvature (Meyer et al. 2003), NaN where undefined",
                    "curvature_status: 0 interior, 1 isolated, 2 boundary, 3 non-manifold, 4 inconsistent "
                    "orientation, 5 degenerate"};
  write_mesh(path, out, write);
}

void run_measure(const MeasureOptions& options) {
  const ReadOptions read = to_read_options(options.input);
  const GeometryData data = read_geometry(options.path, read);
  if (data.mesh.n_faces() == 0) {
    throw FileError(options.path, "", "holds points only (" + std::to_string(data.mesh.n_vertices()) +
                                          " vertices, no faces), but osteon measure needs a mesh");
  }
  validate(data.mesh, "osteon measure: '" + options.path + "'");

  Measurements m;
  metrics::MassPropertiesOptions mass_options;
  mass_options.name = options.path;
  m.mass = metrics::mass_properties(data.mesh, mass_options);
  metrics::CurvatureOptions curvature_options;
  curvature_options.name = options.path;
  m.curvature = metrics::vertex_curvature(data.mesh, curvature_options);
  metrics::MeshQualityOptions quality_options;
  quality_options.name = options.path;
  quality_options.check_self_intersections = options.self_intersections;
  quality_options.self_intersection.max_listed_pairs = options.max_listed_pairs;
  quality_options.sliver_min_angle_deg = options.sliver_min_angle_deg;
  quality_options.sliver_max_angle_deg = options.sliver_max_angle_deg;
  m.quality = metrics::mesh_quality(data.mesh, quality_options);

  Diagnostics diagnostics = data.diagnostics;
  if (auto unit = unit_diagnostic(bounding_box(data.mesh.V), options.path)) diagnostics.push_back(*unit);
  for (const Diagnostics* part : {&m.mass.diagnostics, &m.curvature.diagnostics, &m.quality.diagnostics}) {
    diagnostics.insert(diagnostics.end(), part->begin(), part->end());
  }

  if (!options.curvature_out.empty()) write_curvature(options.curvature_out, data.mesh, m.curvature);
  if (options.json) {
    std::cout << measure_json(data, read, options, m, diagnostics).dump(2) << '\n';
  } else {
    print_human(data, m, diagnostics);
  }
}

}  // namespace

void add_measure(CLI::App& app) {
  auto options = std::make_shared<MeasureOptions>();
  CLI::App* command = app.add_subcommand(
      "measure", "Measure a mesh: area, volume, centroid, inertia and principal axes (closed meshes only), "
                 "per-vertex curvature, triangle quality, topology and self-intersections");
  command->add_option("mesh", options->path, "Triangle mesh file (PLY, OBJ, STL, OFF)")->required();
  add_input_options(*command, options->input);
  command->add_flag("--json", options->json, "Print one JSON object (schema osteon.measure/1) on stdout");
  command->add_option("--curvature-out", options->curvature_out,
                      "Write the mesh with per-vertex curvature fields to this PLY file");
  command->add_flag("!--no-self-intersections", options->self_intersections,
                    "Skip the self-intersection test (CGAL; the slowest part on large meshes)");
  command->add_option("--max-listed-pairs", options->max_listed_pairs,
                      "List at most this many intersecting face pairs in the JSON (the count is complete)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  command->add_option("--sliver-min-angle", options->sliver_min_angle_deg,
                      "A face with an angle below this [deg] is a sliver (needle)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 60.0));
  command->add_option("--sliver-max-angle", options->sliver_max_angle_deg,
                      "A face with an angle above this [deg] is a sliver (cap)")
      ->capture_default_str()
      ->check(CLI::Range(60.0, 180.0));
  command->callback([options] { run_measure(*options); });
}

}  // namespace osteon::cli
