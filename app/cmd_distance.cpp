// osteon distance SCAN MESH: point-to-surface error from every scan point to a mesh, and with
// --coverage-radius-mm the reverse direction (mesh surface to scan: coverage and the symmetric
// Hausdorff distance), docs/metrics.md "On the command line".
#include "cli.h"
#include "json_fields.h"

#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/metrics/coverage.h"
#include "osteon/metrics/distance.h"
#include "osteon/metrics/point_index.h"
#include "osteon/metrics/surface_index.h"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <tbb/global_control.h>
#include <tbb/info.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <iostream>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace osteon::cli {
namespace {


struct DistanceCommand {
  std::string scan_path;
  std::string mesh_path;
  InputOptions input;
  bool force_signed = false;
  std::string out_path;
  std::string colored_path;
  bool json = false;
  std::optional<double> max_distance_mm;
  std::vector<double> tolerances_mm = {0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0};
  int histogram_bins = 40;
  std::optional<double> histogram_max_mm;
  std::optional<double> color_max_mm;
  int threads = 0;  // 0: all cores
  // The reverse direction runs only when at least one radius is given (no cost otherwise).
  std::vector<double> coverage_radii_mm;
  std::optional<double> surface_spacing_mm;  // unset: default_surface_spacing_mm()
};

// JSON number, or null for NaN/Inf (B13: a reason goes next to it where one is needed).
nlohmann::ordered_json number(double x) { return std::isfinite(x) ? nlohmann::ordered_json(x) : nullptr; }
nlohmann::ordered_json number(const std::optional<double>& x) { return x ? number(*x) : nullptr; }

// Refuse to write over an input: the tool never modifies what it measures.
void check_output_spares_inputs(const std::string& out, const char* flag, const DistanceCommand& c) {
  if (out.empty()) return;
  for (const std::string& input : {c.scan_path, c.mesh_path}) {
    if (same_file(out, input)) {
      throw InvalidInput(std::string(flag) + " '" + out + "' is an input file; choose another output path");
    }
  }
}

// ---- colour maps (documented in docs/metrics.md) ----

struct Rgb {
  double r, g, b;
};

// Piecewise-linear interpolation between equally spaced anchors, t in [0, 1].
std::array<std::uint8_t, 3> sample(const std::vector<Rgb>& anchors, double t) {
  t = std::clamp(t, 0.0, 1.0);
  const double x = t * static_cast<double>(anchors.size() - 1);
  const auto k = std::min(static_cast<std::size_t>(x), anchors.size() - 2);
  const double u = x - static_cast<double>(k);
  const Rgb& a = anchors[k];
  const Rgb& b = anchors[k + 1];
  auto channel = [u](double p, double q) { return static_cast<std::uint8_t>(std::lround(p + u * (q - p))); };
  return {channel(a.r, b.r), channel(a.g, b.g), channel(a.b, b.b)};
}

// Matplotlib's viridis (van der Walt & Smith 2015) at t = 0, 0.1, ..., 1: perceptually uniform,
// readable in grey and by colour-blind readers; for unsigned distances.
const std::vector<Rgb> kViridis = {{68, 1, 84},    {72, 36, 117},  {65, 68, 135},  {53, 95, 141},
                                   {42, 120, 142}, {33, 145, 140}, {34, 168, 132}, {68, 191, 112},
                                   {122, 209, 81}, {189, 223, 38}, {253, 231, 37}};
// Moreland's diverging cool-warm map (Moreland 2009, as matplotlib's "coolwarm") at t = 0,
// 0.25, 0.5, 0.75, 1: blue inside, light grey on the surface, red outside; for signed distances.
const std::vector<Rgb> kCoolWarm = {{59, 76, 192}, {141, 176, 254}, {221, 221, 221}, {244, 154, 123}, {180, 4, 38}};
// Points whose sign is undefined (open mesh) in a signed map.
constexpr std::array<std::uint8_t, 3> kUndefinedColour = {0, 0, 0};

PointCloud scan_with_fields(const PointCloud& scan, const metrics::PointToSurfaceResult& r,
                            std::vector<std::string>& dropped) {
  PointCloud out;
  out.P = scan.P;
  out.N = scan.N;
  out.C = scan.C;
  const std::vector<std::string> ours = {"distance", "signed_distance", "face", "bary0", "bary1", "bary2"};
  for (const ScalarField& field : scan.scalars) {
    if (std::find(ours.begin(), ours.end(), field.name) != ours.end()) {
      dropped.push_back(field.name);
    } else {
      out.scalars.push_back(field);
    }
  }
  out.scalars.push_back({"distance", r.distance_mm});
  if (r.signed_computed) out.scalars.push_back({"signed_distance", r.signed_distance_mm});
  out.scalars.push_back({"face", r.face.cast<double>()});
  for (int k = 0; k < 3; ++k) out.scalars.push_back({"bary" + std::to_string(k), r.barycentric.col(k)});
  return out;
}

// Default spacing of the mesh samples for the reverse direction [mm]: the library's 0.25 mm
// (Hausdorff bracket <= 0.144 mm wide; ~1.1 million samples on the VHF tibia), refined to half
// the smallest coverage radius. The radius is the user's statement of the scan's spacing (it
// must exceed it, coverage.h), and the covered fraction is exact except on sub-triangles that
// straddle the edge of the covered region: at h <= r/2 that band is at most half a radius wide.
double default_surface_spacing_mm(const std::vector<double>& radii_mm) {
  return std::min(0.25, 0.5 * *std::min_element(radii_mm.begin(), radii_mm.end()));
}

// The mesh surface against the scan, computed only with --coverage-radius-mm.
struct ReverseDirection {
  metrics::SurfaceToScanResult surface_to_scan;
  metrics::ScanSurfaceHausdorff hausdorff;
  double spacing_mm = 0;
  bool spacing_default = true;
  double index_s = 0, query_s = 0;  // wall time: scan k-d tree; sampling, queries, statistics
  double cpu_s = 0;
};

ReverseDirection reverse_direction(const DistanceCommand& c, const PointCloud& scan, const TriMesh& mesh,
                                   const metrics::PointToSurfaceResult& forward) {
  ReverseDirection out;
  const double cpu_start = process_cpu_s();
  out.spacing_default = !c.surface_spacing_mm.has_value();
  out.spacing_mm = c.surface_spacing_mm ? *c.surface_spacing_mm : default_surface_spacing_mm(c.coverage_radii_mm);
  auto phase = Clock::now();
  const metrics::PointIndex scan_index(scan.P);
  out.index_s = seconds_since(phase);
  phase = Clock::now();
  metrics::SurfaceToScanOptions options;
  options.sampling.sample_spacing_mm = out.spacing_mm;
  options.coverage_radii_mm = c.coverage_radii_mm;
  // No cut-off here: far-away mesh surface is what this direction is meant to show.
  options.statistics.histogram_bins = 1;
  try {
    out.surface_to_scan = metrics::surface_to_scan(mesh, scan_index, options);
  } catch (const InvalidInput& e) {
    // The one option left to fail here is the spacing (too many samples); name the flag and file.
    throw InvalidInput(std::string(out.spacing_default ? "default surface spacing (--surface-spacing-mm) "
                                                       : "--surface-spacing-mm ") +
                       fixed(out.spacing_mm, 6) + " mm on mesh '" + c.mesh_path + "': " + e.what());
  }
  // Every point's distance, before any cut-off: the Hausdorff distance is a maximum over all.
  out.hausdorff = metrics::scan_surface_hausdorff(forward.distance_mm, out.surface_to_scan);
  out.query_s = seconds_since(phase);
  out.cpu_s = process_cpu_s() - cpu_start;
  return out;
}

// The symmetric Hausdorff distance counting only the scan points the cut-off keeps: a scan with
// its support (slab, clamps) in view has a Hausdorff distance of the support's size otherwise.
struct CutOffHausdorff {
  double scan_to_mesh_mm, symmetric_mm, upper_bound_mm;
};
std::optional<CutOffHausdorff> cut_off_hausdorff(const ReverseDirection& rev, const metrics::DistanceStatistics& st) {
  if (!st.max_distance_mm || st.summary.count == 0) return std::nullopt;
  const metrics::ScanSurfaceHausdorff& h = rev.hausdorff;
  return CutOffHausdorff{st.summary.max, std::max(st.summary.max, h.surface_to_scan_mm),
                         std::max(st.summary.max, h.surface_to_scan_upper_bound_mm)};
}

nlohmann::ordered_json reverse_json(const ReverseDirection& rev, const metrics::DistanceStatistics& forward) {
  const metrics::SurfaceToScanResult& r = rev.surface_to_scan;
  const metrics::ValueSummary& s = r.statistics.summary;
  nlohmann::ordered_json j;
  j["direction"] = "mesh surface samples to their nearest scan point";
  j["spacing_mm"] = rev.spacing_mm;
  j["spacing_source"] = rev.spacing_default ? "default: min(0.25 mm, smallest radius / 2)" : "--surface-spacing-mm";
  j["samples"] = r.samples.size();
  j["max_subedge_mm"] = r.samples.max_subedge_mm;
  j["covering_radius_mm"] = r.samples.covering_radius_mm;
  j["area_mm2"] = r.area_mm2;
  nlohmann::ordered_json d;
  add_distance_summary_mm(d, s);
  d["max_mm"] = r.max_mm;
  d["max_upper_bound_mm"] = r.max_upper_bound_mm;
  d["farthest_sample_mm"] =
      r.farthest_sample >= 0 ? vector_json(r.samples.P.row(r.farthest_sample).transpose()) : nullptr;
  j["surface_to_scan"] = d;
  nlohmann::ordered_json coverage = nlohmann::ordered_json::array();
  for (const metrics::Coverage& cov : r.coverage) {
    coverage.push_back({{"radius_mm", cov.radius_mm},
                        {"share", number(cov.covered_fraction)},
                        {"covered_area_mm2", cov.covered_area_mm2},
                        {"unsupported_area_mm2", cov.unsupported_area_mm2}});
  }
  j["coverage"] = coverage;
  const metrics::ScanSurfaceHausdorff& h = rev.hausdorff;
  j["hausdorff"] = {{"scan_to_mesh_mm", h.scan_to_surface_mm},
                    {"farthest_scan_point", h.farthest_scan_point},
                    {"mesh_to_scan_mm", h.surface_to_scan_mm},
                    {"mesh_to_scan_upper_bound_mm", h.surface_to_scan_upper_bound_mm},
                    {"symmetric_mm", h.hausdorff_mm},
                    {"upper_bound_mm", h.hausdorff_upper_bound_mm}};
  const std::optional<CutOffHausdorff> cut = cut_off_hausdorff(rev, forward);
  j["hausdorff"]["with_cut_off"] = cut ? nlohmann::ordered_json{{"scan_to_mesh_mm", cut->scan_to_mesh_mm},
                                                                {"symmetric_mm", cut->symmetric_mm},
                                                                {"upper_bound_mm", cut->upper_bound_mm}}
                                       : nlohmann::ordered_json(nullptr);
  return j;
}

void run_distance(const DistanceCommand& c) {
  const auto start = Clock::now();
  keep_freed_memory();
  std::optional<tbb::global_control> thread_limit;
  if (c.threads < 0) throw InvalidInput("--threads must be >= 0 (0: all cores), got " + std::to_string(c.threads));
  if (c.threads > 0) {
    thread_limit.emplace(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(c.threads));
  }
  if (c.histogram_bins < 1) throw InvalidInput("--histogram-bins must be >= 1, got " + std::to_string(c.histogram_bins));
  if (c.max_distance_mm && !(*c.max_distance_mm > 0)) {
    throw InvalidInput("--max-distance-mm must be > 0, got " + std::to_string(*c.max_distance_mm));
  }
  for (const double t : c.tolerances_mm) {
    if (!(t > 0)) throw InvalidInput("--tolerance-mm: every tolerance must be > 0 mm, got " + std::to_string(t));
  }
  if (c.color_max_mm && !(*c.color_max_mm > 0)) {
    throw InvalidInput("--color-max-mm must be > 0, got " + std::to_string(*c.color_max_mm));
  }
  for (const double r : c.coverage_radii_mm) {
    if (!(r > 0) || !std::isfinite(r)) {
      throw InvalidInput("--coverage-radius-mm: every radius must be finite and > 0 mm, got " + std::to_string(r));
    }
  }
  if (c.surface_spacing_mm && (!(*c.surface_spacing_mm > 0) || !std::isfinite(*c.surface_spacing_mm))) {
    throw InvalidInput("--surface-spacing-mm must be finite and > 0 mm, got " + std::to_string(*c.surface_spacing_mm));
  }
  check_output_spares_inputs(c.out_path, "--out", c);
  check_output_spares_inputs(c.colored_path, "--colored", c);
  const ReadOptions read = to_read_options(c.input);

  auto phase = Clock::now();
  const double cpu_start = process_cpu_s();
  // Only --out and --colored carry the scan's normals and fields; without them they are not read.
  ReadOptions scan_read = read;
  scan_read.positions_only = c.out_path.empty() && c.colored_path.empty();
  const PointCloud scan = read_point_cloud(c.scan_path, scan_read);
  const double load_scan_s = seconds_since(phase);
  if (scan.n_points() == 0) throw InvalidInput("scan '" + c.scan_path + "' holds no points");
  phase = Clock::now();
  TriMesh mesh = read_mesh(c.mesh_path, read);
  const double load_mesh_s = seconds_since(phase);
  const Eigen::Index mesh_vertices = mesh.n_vertices(), mesh_faces = mesh.n_faces();

  const double cpu_loaded = process_cpu_s();
  phase = Clock::now();
  const metrics::SurfaceIndex index(mesh);
  // The index keeps its own copy. Unless the reverse direction samples the mesh, it goes now,
  // and the queries' buffers reuse its memory instead of faulting in 90 MB more at 6.7M points.
  if (c.coverage_radii_mm.empty()) mesh = TriMesh{};
  const double build_s = seconds_since(phase);
  const double cpu_built = process_cpu_s();

  metrics::PointToSurfaceOptions options;
  options.sign = c.force_signed ? metrics::SignMode::Always : metrics::SignMode::Auto;
  options.statistics.tolerances_mm = c.tolerances_mm;
  options.statistics.max_distance_mm = c.max_distance_mm;
  options.statistics.histogram_bins = c.histogram_bins;
  options.statistics.histogram_max_mm = c.histogram_max_mm;
  options.keep_barycentrics = !c.out_path.empty();  // only the per-point PLY uses them
  const metrics::PointToSurfaceResult r = metrics::point_to_surface(scan.P, index, options);
  const double cpu_measured = process_cpu_s();
  const metrics::DistanceStatistics& st = r.statistics;
  const metrics::ValueSummary& s = st.summary;
  std::optional<ReverseDirection> reverse;
  if (!c.coverage_radii_mm.empty()) reverse = reverse_direction(c, scan, mesh, r);

  phase = Clock::now();
  std::vector<std::string> dropped;
  if (!c.out_path.empty()) {
    WriteOptions write;
    write.float32_when_exact = true;  // x, y, z keep the input's float type when they are exactly floats
    write.comments = {"osteon distance: per-point distance from '" + c.scan_path + "' to '" + c.mesh_path + "'",
                      "distance: unsigned distance to the closest point of the mesh [mm]",
                      "face: index of the closest triangle (lowest index on ties); bary0..2: barycentric "
                      "weights of its corners",
                      "x, y, z (and normals) as read, in mm: float32 when every input value is a float32"};
    if (r.signed_computed) {
      write.comments.push_back("signed_distance [mm]: positive outside, negative inside, nan where undefined");
    }
    write_point_cloud(c.out_path, scan_with_fields(scan, r, dropped), write);
  }
  std::optional<double> colour_scale_mm;
  if (!c.colored_path.empty()) {
    // Default scale: the P99 of the distances, so that a few outliers do not wash the map out.
    colour_scale_mm = c.color_max_mm ? *c.color_max_mm : (s.p99 > 0 ? s.p99 : 1.0);
    PointCloud coloured;
    coloured.P = scan.P;
    coloured.N = scan.N;
    coloured.C.resize(scan.n_points(), 3);
    WriteOptions write;
    write.float32_when_exact = true;
    for (Eigen::Index i = 0; i < scan.n_points(); ++i) {
      std::array<std::uint8_t, 3> rgb;
      if (r.signed_computed) {
        const double v = r.signed_distance_mm[i];
        rgb = std::isnan(v) ? kUndefinedColour : sample(kCoolWarm, 0.5 + 0.5 * v / *colour_scale_mm);
      } else {
        rgb = sample(kViridis, r.distance_mm[i] / *colour_scale_mm);
      }
      coloured.C.row(i) << rgb[0], rgb[1], rgb[2];
    }
    coloured.scalars.push_back({"distance", r.distance_mm});
    if (r.signed_computed) coloured.scalars.push_back({"signed_distance", r.signed_distance_mm});
    const std::string scale = fixed(*colour_scale_mm, 6);
    write.comments = {"osteon distance colour map from '" + c.scan_path + "' to '" + c.mesh_path + "'"};
    if (r.signed_computed) {
      write.comments.push_back("colour map: cool-warm (Moreland 2009) of signed_distance, -" + scale +
                               " mm = blue (59,76,192), 0 mm = grey (221,221,221), +" + scale +
                               " mm = red (180,4,38), clamped beyond; black = sign undefined");
    } else {
      write.comments.push_back("colour map: viridis of distance, 0 mm = (68,1,84) to " + scale +
                               " mm = (253,231,37), clamped beyond");
    }
    write_point_cloud(c.colored_path, coloured, write);
  }
  const double write_s = seconds_since(phase);

  nlohmann::ordered_json j;
  j["schema"] = "osteon.distance/1";
  j["scan"] = {{"path", c.scan_path}, {"points", scan.n_points()}};
  j["mesh"] = {{"path", c.mesh_path},
               {"vertices", mesh_vertices},
               {"faces", mesh_faces},
               {"closed", r.mesh_closed},
               {"degenerate_faces", index.n_degenerate_faces()}};
  j["unit"] = "mm";
  j["signed"] = r.signed_computed;
  j["count"] = s.count;
  add_distance_summary_mm(j, s);
  j["max_mm"] = s.max;
  j["mean_signed_mm"] = number(st.mean_signed_mm);
  j["sd_signed_mm"] = number(st.sd_signed_mm);
  j["n_signed"] = st.n_signed;
  if (!r.signed_computed) j["signed_reason"] = "mesh is open or non-manifold (use --signed to force)";
  j["sign_undefined"] = r.n_sign_undefined;
  nlohmann::ordered_json within = nlohmann::ordered_json::array();
  for (std::size_t k = 0; k < st.tolerances_mm.size(); ++k) {
    within.push_back({{"tolerance_mm", st.tolerances_mm[k]}, {"share", st.share_within[k]}});
  }
  j["share_within"] = within;
  j["histogram"] = {{"edges_mm", st.histogram.edges_mm},
                    {"counts", st.histogram.counts},
                    {"weight_fractions", st.histogram.weight_fractions}};
  j["cut_off_mm"] = number(st.max_distance_mm);
  j["n_excluded"] = st.n_excluded;
  j["excluded_fraction"] = st.excluded_weight_fraction;
  if (reverse) j["reverse"] = reverse_json(*reverse, st);
  nlohmann::ordered_json timings = {{"load_scan", load_scan_s},
                                    {"load_mesh", load_mesh_s},
                                    {"build_index", build_s},
                                    {"sign_setup", r.timings.sign_setup_s},
                                    {"query", r.timings.query_s},
                                    {"statistics", r.timings.statistics_s}};
  nlohmann::ordered_json cpu = {{"load", cpu_loaded - cpu_start},
                                {"build_index", cpu_built - cpu_loaded},
                                {"distance", cpu_measured - cpu_built}};
  if (reverse) {
    timings["reverse_index"] = reverse->index_s;
    timings["reverse"] = reverse->query_s;
    cpu["reverse"] = reverse->cpu_s;
  }
  timings["write"] = write_s;
  timings["total"] = seconds_since(start);
  cpu["total"] = process_cpu_s() - cpu_start;
  j["timings_s"] = timings;
  j["cpu_s"] = cpu;
  j["threads"] = c.threads > 0 ? c.threads : tbb::info::default_concurrency();
  nlohmann::ordered_json outputs = nlohmann::ordered_json::object();
  if (!c.out_path.empty()) outputs["per_point"] = c.out_path;
  if (!c.colored_path.empty()) {
    outputs["colored"] = c.colored_path;
    outputs["color_scale_mm"] = *colour_scale_mm;
  }
  j["outputs"] = outputs;
  nlohmann::ordered_json diagnostics = nlohmann::ordered_json::array();
  for (const Diagnostic& d : r.diagnostics) diagnostics.push_back({{"code", d.code}, {"message", d.message}});
  if (reverse) {
    for (const Diagnostic& d : reverse->surface_to_scan.diagnostics) {
      diagnostics.push_back({{"code", d.code}, {"message", d.message}});
    }
  }
  for (const std::string& name : dropped) {
    diagnostics.push_back({{"code", "distance.field_replaced"},
                           {"message", "the scan's own '" + name + "' field was replaced in --out"}});
  }
  j["diagnostics"] = diagnostics;

  if (c.json) {
    std::cout << j.dump(2) << '\n';
    return;
  }
  std::cout << c.scan_path << " (" << scan.n_points() << " points) to " << c.mesh_path << " (" << mesh_faces
            << " triangles, " << (r.mesh_closed ? "closed" : "open") << ")\n";
  std::cout << "  distance    mean " << fixed(s.mean, 4) << "  RMS " << fixed(s.rms, 4) << "  SD " << fixed(s.sd, 4)
            << "  median " << fixed(s.median, 4) << " mm\n";
  std::cout << "              P90 " << fixed(s.p90, 4) << "  P95 " << fixed(s.p95, 4) << "  P99 " << fixed(s.p99, 4)
            << "  max " << fixed(s.max, 4) << " mm  (" << s.count << " points)\n";
  if (r.signed_computed) {
    std::cout << "  signed      mean (bias) "
              << (st.mean_signed_mm ? fixed(*st.mean_signed_mm, 4) + " mm" : std::string("n/a")) << ", sign undefined for "
              << r.n_sign_undefined << " points\n";
  }
  std::cout << "  within     ";
  for (std::size_t k = 0; k < st.tolerances_mm.size(); ++k) {
    std::cout << ' ' << fixed(st.tolerances_mm[k], 3) << " mm: " << fixed(100 * st.share_within[k], 1) << "%";
  }
  std::cout << '\n';
  if (st.max_distance_mm) {
    std::cout << "  cut-off     " << fixed(*st.max_distance_mm, 4) << " mm: " << st.n_excluded << " points excluded ("
              << fixed(100 * st.excluded_weight_fraction, 2) << "%)\n";
  }
  if (reverse) {
    const metrics::SurfaceToScanResult& rs = reverse->surface_to_scan;
    const metrics::ValueSummary& v = rs.statistics.summary;
    const metrics::ScanSurfaceHausdorff& h = reverse->hausdorff;
    std::cout << "  reverse     mesh to scan: mean " << fixed(v.mean, 4) << "  RMS " << fixed(v.rms, 4) << "  P95 "
              << fixed(v.p95, 4) << "  max " << fixed(rs.max_mm, 4) << " mm  (" << rs.samples.size()
              << " samples, spacing " << fixed(reverse->spacing_mm, 3) << " mm)\n";
    std::cout << "  coverage    ";
    for (std::size_t k = 0; k < rs.coverage.size(); ++k) {
      std::cout << (k ? "  " : "") << fixed(rs.coverage[k].radius_mm, 3)
                << " mm: " << fixed(100 * rs.coverage[k].covered_fraction, 1) << "%";
    }
    std::cout << ";  Hausdorff " << fixed(h.hausdorff_mm, 4) << " to " << fixed(h.hausdorff_upper_bound_mm, 4)
              << " mm";
    if (const std::optional<CutOffHausdorff> cut = cut_off_hausdorff(*reverse, st)) {
      std::cout << " (" << fixed(cut->symmetric_mm, 4) << " to " << fixed(cut->upper_bound_mm, 4)
                << " mm within the cut-off)\n";
    } else {
      std::cout << " (scan to mesh " << fixed(h.scan_to_surface_mm, 4) << ", mesh to scan "
                << fixed(h.surface_to_scan_mm, 4) << " mm)\n";
    }
  }
  std::cout << "  time        load " << fixed(load_scan_s + load_mesh_s, 2) << " s, index " << fixed(build_s, 2)
            << " s, query " << fixed(r.timings.query_s, 2) << " s, statistics " << fixed(r.timings.statistics_s, 2);
  if (reverse) std::cout << " s, reverse " << fixed(reverse->index_s + reverse->query_s, 2);
  std::cout << " s, total " << fixed(seconds_since(start), 2) << " s\n";
  for (const Diagnostic& d : r.diagnostics) {
    if (d.code != "distance.cut_off") print_warning(d.message);
  }
  if (reverse) {
    for (const Diagnostic& d : reverse->surface_to_scan.diagnostics) print_warning(d.message);
  }
  for (const std::string& name : dropped) print_warning("the scan's own '" + name + "' field was replaced in --out");
}

}  // namespace

void add_distance(CLI::App& app) {
  auto c = std::make_shared<DistanceCommand>();
  CLI::App* command = app.add_subcommand(
      "distance", "Point-to-surface error: exact distance from every scan point to the closest point of a mesh, "
                  "with signed distances (positive outside) on closed meshes, and summary statistics");
  command->add_option("scan", c->scan_path, "Point set (PLY, XYZ/ASC/PTS, PCD, or any mesh's vertices)")
      ->required()
      ->check(CLI::ExistingFile);
  command->add_option("mesh", c->mesh_path, "Triangle mesh (PLY, OBJ, STL, OFF)")->required()->check(CLI::ExistingFile);
  add_input_options(*command, c->input);
  command->add_flag("--signed", c->force_signed,
                    "Signed distances even on an open mesh (NaN where the sign is undefined); closed meshes "
                    "always get them");
  command->add_option("--out", c->out_path,
                      "Per-point PLY: the scan's points plus distance, signed_distance, face, bary0..2");
  command->add_option("--colored", c->colored_path, "Coloured PLY of the scan (colour scale in its comments)");
  command->add_flag("--json", c->json, "Print one JSON object (schema osteon.distance/1) instead of text");
  command->add_option("--max-distance-mm", c->max_distance_mm,
                      "Cut-off: points farther than this are left out of the statistics and counted [mm]");
  command->add_option("--tolerance-mm", c->tolerances_mm, "Tolerances for 'share within' [mm], > 0")
      ->capture_default_str();
  command->add_option("--histogram-bins", c->histogram_bins, "Histogram bins on [0, --histogram-max-mm]")
      ->capture_default_str();
  command->add_option("--histogram-max-mm", c->histogram_max_mm,
                      "Upper edge of the histogram [mm] (default: the largest included distance)");
  command->add_option("--color-max-mm", c->color_max_mm,
                      "Distance at the end of the colour scale [mm] (default: the P99 distance)");
  CLI::Option* radii = command->add_option(
      "--coverage-radius-mm", c->coverage_radii_mm,
      "Also the reverse direction: sample the mesh surface, send each sample to its nearest scan point, "
      "report the share of the surface within each radius of the scan [mm], > 0 (a list, or repeated) and "
      "the symmetric Hausdorff distance with its sampling bound");
  command->add_option("--surface-spacing-mm", c->surface_spacing_mm,
                      "Spacing of the mesh samples for --coverage-radius-mm [mm], > 0 (default: the smaller of "
                      "0.25 mm and half the smallest radius)")
      ->needs(radii);
  command->add_option("--threads", c->threads, "Worker threads (0: all cores)")->capture_default_str();
  command->callback([c] { run_distance(*c); });
}

}  // namespace osteon::cli
