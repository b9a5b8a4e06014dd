// osteon::metrics: triangle quality, edge lengths, topology and self-intersections of a mesh.
//
// Definitions (docs/metrics.md, "Mesh quality"):
// - angles: the three interior angles of every face, atan2(‖u×v‖, u·v) [deg];
// - radius ratio ρ = R / (2 r), circumradius over twice the inradius, = abc / (8 (s−a)(s−b)(s−c))
//   with s the half perimeter: 1 for an equilateral triangle, growing without bound as the
//   triangle degenerates (P. P. Pébay and T. J. Baker, "Analysis of triangle quality measures",
//   Math. Comp. 72, 2003; the Verdict library's "radius ratio");
// - edge-altitude ratio: longest edge over shortest altitude, ℓ_max² / (2 A): 2/√3 ≈ 1.1547 for an
//   equilateral triangle. This is what CGAL calls PMP::face_aspect_ratio();
// - a sliver is a face with an angle below `sliver_min_angle_deg` (a needle) or above
//   `sliver_max_angle_deg` (a cap), or of zero area;
// - self-intersections: pairs of faces whose triangles intersect other than in a shared edge or
//   vertex, found with CGAL::Polygon_mesh_processing::self_intersections (exact predicates).
#pragma once

#include "osteon/core/diagnostic.h"
#include "osteon/core/mesh.h"
#include "osteon/core/topology.h"
#include "osteon/metrics/selection.h"
#include "osteon/metrics/statistics.h"

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace osteon::metrics {

struct SelfIntersectionOptions {
  /// How many intersecting face pairs to list (the count is always complete); >= 0.
  std::int64_t max_listed_pairs = 100;
  /// Names the mesh in exception messages; empty: "mesh".
  std::string name;
};

struct SelfIntersections {
  /// Face pairs (f < g) whose triangles intersect other than in a shared edge or vertex: two
  /// faces crossing, touching away from their shared elements, or overlapping in a plane
  /// (back-to-back duplicate faces are a pair).
  std::int64_t n_intersecting_pairs = 0;
  std::int64_t n_faces_involved = 0;  ///< distinct faces in those pairs
  /// The first max_listed_pairs pairs in (f, g) order; faces are indices into mesh.F.
  std::vector<std::array<std::int32_t, 2>> pairs;
  /// Faces that are not tested: a repeated vertex index or three collinear points (exact
  /// predicate). CGAL cannot intersect a segment-like face; they are listed in quality
  /// counts and topology instead (Known limitation: a degenerate face piercing another
  /// face is not detected).
  std::int64_t n_degenerate_faces_skipped = 0;
};

/// Every pair of faces that intersect improperly, with CGAL PMP on a CGAL::Surface_mesh with the
/// Exact_predicates_inexact_constructions_kernel. The mesh may be open, non-manifold or
/// inconsistently oriented: faces that cannot join a manifold halfedge structure get their own
/// vertex copies, and every reported pair whose faces share a vertex in `mesh` is re-tested with
/// that sharing restored, so that the answer is the one CGAL gives for the mesh as it is.
/// Sequential; O((F + k) log F) for k candidate pairs.
/// Throws InvalidInput on non-finite coordinates or out-of-range indices, DependencyError if
/// CGAL throws.
SelfIntersections self_intersections(const TriMesh& mesh, const SelfIntersectionOptions& options = {});

struct MeshQualityOptions {
  double sliver_min_angle_deg = 10;   ///< faces with an angle below this are needles; in (0, 60)
  double sliver_max_angle_deg = 160;  ///< faces with an angle above this are caps; in (60, 180)
  int angle_histogram_bins = 18;      ///< equal bins on [0, 180] deg; >= 1
  bool check_self_intersections = true;
  SelfIntersectionOptions self_intersection;
  /// Names the mesh in exception messages; empty: "mesh".
  std::string name;
  /// Region mask (selection.h): every per-face statistic, the edge lengths (edges of selected
  /// faces) and the self-intersections (pairs with at least one selected face) cover the
  /// selected faces only; `topology` stays that of the whole mesh (holes and non-manifold edges
  /// are properties of the surface, not of a patch of it).
  IndexSelection faces;
};

struct AngleHistogram {
  std::vector<double> edges_deg;      ///< bins + 1 edges from 0 to 180
  std::vector<std::int64_t> counts;   ///< angles per bin; the last bin is closed on the right
};

struct MeshQuality {
  /// All interior angles of the faces that have angles (non-zero edge lengths), unweighted [deg].
  ValueSummary angles_deg;
  AngleHistogram angle_histogram;
  ValueSummary min_angle_deg;   ///< per face, the smallest of its angles [deg]
  ValueSummary max_angle_deg;   ///< per face, the largest [deg]
  ValueSummary radius_ratio;    ///< per face of non-zero area, R/(2r) (dimensionless, >= 1)
  ValueSummary edge_altitude_ratio;  ///< per face of non-zero area, longest edge / shortest altitude
  std::int64_t n_faces_selected = 0;   ///< faces the region mask selects (all without one)
  std::int64_t n_faces_measured = 0;   ///< faces without a repeated index or zero-length edge
  std::int64_t n_zero_area_faces = 0;  ///< of those, collinear corners (area 0 in double)
  std::int64_t n_slivers = 0;          ///< needles, caps or zero-area faces (each face once)
  std::int64_t n_needles = 0;          ///< smallest angle < sliver_min_angle_deg
  std::int64_t n_caps = 0;             ///< largest angle > sliver_max_angle_deg
  double sliver_min_angle_deg = 0, sliver_max_angle_deg = 0;  ///< the thresholds used
  ValueSummary edge_length_mm;  ///< over distinct undirected edges (each once), unweighted [mm]
  MeshTopology topology;        ///< mesh_topology(mesh)
  bool self_intersections_checked = false;
  SelfIntersections self_intersections;
  /// quality.slivers, quality.self_intersections, quality.zero_area_faces,
  /// quality.empty_selection (the region mask selects no face: every summary has count 0).
  Diagnostics diagnostics;
};

/// Shapes: mesh.V #V×3 [mm], mesh.F #F×3. Faces with a repeated index are left out of every
/// per-face statistic (they are counted in topology.n_degenerate_faces).
/// Throws InvalidInput on bad coordinates, indices or options (naming the option and value).
MeshQuality mesh_quality(const TriMesh& mesh, const MeshQualityOptions& options = {});

}  // namespace osteon::metrics
