// osteon::metrics: deterministic area-weighted sampling of a triangle mesh surface, Metro style.
//
// Cignoni, Rocchini, Scopigno 1998, "Metro: measuring error on simplified surfaces" (Computer
// Graphics Forum 17(2)) sample every vertex, points along every edge and points inside every
// face, so that the maximum of a distance over the samples catches the vertices and creases
// where it usually lies, while the area-weighted mean approximates the surface integral.
//
// Scheme (docs/metrics.md, "Surface sampling"): face f (area A_f, longest edge L_f) is split
// into n_f^2 similar sub-triangles by the regular barycentric lattice (i, j, k)/n_f, i+j+k = n_f,
// with n_f = max(1, ceil(L_f / sample_spacing_mm)), so that no sub-triangle edge is longer than
// the spacing. Every lattice node is a sample; a node gets from face f the weight of the composite
// linear-interpolation rule on that lattice (each sub-triangle gives a third of its area
// A_f / n_f^2 to each of its three corners):
//   face corner           A_f / (3 n_f^2)   (1 sub-triangle)
//   node inside an edge   A_f / n_f^2       (3 sub-triangles)
//   node inside the face  2 A_f / n_f^2     (6 sub-triangles)
// Nodes at the same place on a shared edge (same mesh vertex, or same rational edge parameter
// t = k/n seen from the edge's lower-index end) are one sample whose weight is the sum over the
// faces that share it. Hence:
// - the weights sum to the mesh area (to rounding): each face's node weights sum to A_f;
// - the weighted sum of a function g is the integral of its piecewise linear interpolant on the
//   lattice: exact for g linear on each face, O(h^2) for smooth g, and within h of the integral
//   for any 1-Lipschitz g such as a distance (h = longest sub-triangle edge <= spacing);
// - every surface point lies within covering_radius_mm <= spacing / sqrt(3) of a sample, which
//   bounds the true maximum of a 1-Lipschitz function from its sampled maximum.
// The lattice needs no random numbers (nothing to seed) and is identical for any thread count.
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <string_view>
#include <vector>

#include "osteon/core/mesh.h"
#include "osteon/metrics/selection.h"

namespace osteon::metrics {

/// Where a sample lies: on a mesh vertex, inside an edge, or inside a face.
enum class SampleKind : std::uint8_t { Vertex = 0, Edge = 1, Face = 2 };

struct SurfaceSamplingOptions {
  /// Target sample spacing [mm]; finite and > 0. Face f gets n_f = max(1, ceil(L_f / spacing))
  /// lattice divisions (L_f its longest edge), so no sub-triangle edge exceeds it. There are
  /// about 1.6-2 * area / spacing^2 samples once the spacing is below the edge lengths (the VHF
  /// talus, 6,814 mm^2: 199,290 at the default; the tibia, 36,801 mm^2: 1,086,160), and the
  /// Hausdorff bound (covering_radius_mm) is at most spacing / sqrt(3).
  double sample_spacing_mm = 0.25;
  /// Refuse to sample when the faces' lattices would hold more nodes than this (a spacing far
  /// too small for the mesh, e.g. metres read as millimetres); > 0.
  std::int64_t max_samples = 200'000'000;
};

/// The samples of one mesh. Rows are ordered: vertex samples (increasing vertex index), then edge
/// samples (edges by (lower, higher) vertex index, then by increasing t), then face-interior
/// samples (by face, then by lattice row i, then column j).
struct SurfaceSamples {
  Points3 P;                         ///< #S×3 sample positions [mm]
  Eigen::VectorXd weight_mm2;        ///< #S area each sample stands for [mm^2]; sums to area_mm2
  /// #S a face the sample lies on: for a vertex sample the lowest face using the vertex, for an
  /// edge sample the lowest face having the edge, for a face sample its own face.
  Eigen::VectorXi face;
  /// #S×3 barycentric coordinates of the sample on `face` (columns: corners 0, 1, 2 of F.row(face));
  /// P.row(s) = Σ_c barycentric(s, c) * V.row(F(face(s), c)) to rounding.
  Points3 barycentric;
  std::vector<SampleKind> kind;      ///< #S
  /// #V the row of vertex v's sample, or -1 for a vertex no face references (not on the surface).
  Eigen::VectorXi vertex_sample;
  /// The per-face rule, as compressed rows: face f's lattice nodes are entries
  /// face_node_offset[f] .. face_node_offset[f+1]-1, node e being sample face_node_sample[e] with
  /// the weight face_node_weight_mm2[e] it receives from f (corners first, then the nodes inside
  /// edge 0 (corner 0 -> 1), edge 1 (1 -> 2), edge 2 (2 -> 0), then the interior). A sample's
  /// weight_mm2 is the sum of its entries, and face f's entries sum to its area.
  std::vector<std::int64_t> face_node_offset;  ///< #F+1
  std::vector<std::int32_t> face_node_sample;
  std::vector<double> face_node_weight_mm2;
  Eigen::VectorXi face_divisions;    ///< #F n_f
  double area_mm2 = 0;               ///< Σ_f A_f, A_f = |(v1 - v0) × (v2 - v0)| / 2 [mm^2]
  /// Longest sub-triangle edge, max_f L_f / n_f [mm] (<= sample_spacing_mm); also the bound on
  /// how far the weighted mean of a 1-Lipschitz function is from its area mean.
  double max_subedge_mm = 0;
  /// Every point of the surface is within this distance of a sample [mm]:
  /// max_subedge_mm / sqrt(3) (the farthest point of a triangle from its nearest corner is its
  /// circumcentre when acute, R = L / (2 sin θ_max) <= L / sqrt(3); at most L/2 otherwise).
  double covering_radius_mm = 0;
  std::int64_t n_vertex_samples = 0, n_edge_samples = 0, n_face_samples = 0;

  Eigen::Index size() const { return P.rows(); }
};

/// Samples the surface of `mesh` (#V×3 mm, #F×3) by the lattice scheme above.
/// Degenerate input: zero-area faces (repeated or collinear corners) get samples of zero weight
/// (their distances still count in maxima); unreferenced vertices get no sample; a mesh without
/// faces gives no samples. Duplicated faces are sampled twice (their area counts twice, as in
/// the area of the mesh).
/// Throws InvalidInput for an invalid mesh (validate()), a spacing that is not finite and > 0
/// ("SurfaceSamplingOptions::sample_spacing_mm must be > 0, got ..."), or more lattice nodes than
/// options.max_samples.
/// Complexity: O(F log F + S), parallel over faces; the output does not depend on the thread count.
SurfaceSamples sample_surface(const TriMesh& mesh, const SurfaceSamplingOptions& options = {});

/// The samples of a face subset (a region mask, selection.h): what sampling the submesh of the
/// selected faces alone would give, without sampling again. A sample on the boundary between a
/// selected and an unselected face keeps only the weight the selected faces give it, so
/// weight_mm2 sums to the area of the selected faces and the weighted statistics of any
/// per-sample value equal those over the submesh's own samples (same lattice, same nodes).
struct SampleSubset {
  std::vector<bool> selected;  ///< #S: the sample is a lattice node of a selected face
  Eigen::VectorXd weight_mm2;  ///< #S: Σ of face_node_weight_mm2 over the selected faces (0 elsewhere)
  std::int64_t n_selected = 0; ///< samples selected (zero-weight ones of zero-area faces included)
  std::int64_t n_faces = 0;    ///< faces selected
  double area_mm2 = 0;         ///< area of the selected faces (Σ weight_mm2, Neumaier) [mm^2]
};

/// Restricts `samples` (of a mesh with #F faces) to the faces `faces` selects; `option` names the
/// selection in errors (see selection_mask). Throws InvalidInput for an index outside [0, #F).
SampleSubset sample_subset(const SurfaceSamples& samples, const IndexSelection& faces, std::string_view option);

/// Gathers the selected rows of a per-sample vector (in sample order).
Eigen::VectorXd selected_values(const SampleSubset& subset, const Eigen::Ref<const Eigen::VectorXd>& values);

/// Per-vertex values from per-sample values: out[v] = values[vertex_sample[v]], NaN for vertices
/// without a sample. Throws InvalidInput unless values has one entry per sample.
Eigen::VectorXd vertex_values(const SurfaceSamples& samples, const Eigen::Ref<const Eigen::VectorXd>& values);

/// Per-face maximum of per-sample values over the face's lattice nodes (corners and edges
/// included); -infinity for no face (never happens: every face has its 3 corners).
Eigen::VectorXd face_max(const SurfaceSamples& samples, const Eigen::Ref<const Eigen::VectorXd>& values);

/// Per-face area mean of per-sample values under the face's own rule:
/// Σ_e face_node_weight_mm2[e] * values[face_node_sample[e]] / A_f; for a zero-area face, the
/// plain mean over its nodes. With values in {0, 1} this is the fraction of the face's area where
/// a condition holds (e.g. unsupported by the scan).
Eigen::VectorXd face_mean(const SurfaceSamples& samples, const Eigen::Ref<const Eigen::VectorXd>& values);

}  // namespace osteon::metrics
