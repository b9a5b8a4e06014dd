// osteon::metrics: per-vertex mean, Gaussian and principal curvature of a triangle mesh.
//
// Estimator (docs/metrics.md, "Curvature"): the discrete operators of M. Meyer, M. Desbrun,
// P. Schröder and A. H. Barr, "Discrete Differential-Geometry Operators for Triangulated
// 2-Manifolds", Visualization and Mathematics III, 2003:
// - mixed area A_i (their Fig. 4): the Voronoi area of vertex i inside each non-obtuse incident
//   triangle, (1/8) Σ (cot α |x_i−x_j|² + ...); half the triangle's area when the triangle is
//   obtuse at i, a quarter when it is obtuse elsewhere. The A_i of all vertices partition the
//   surface: Σ_i A_i = total area.
// - mean curvature normal K_i = 1/(2 A_i) Σ_j (cot α_ij + cot β_ij)(x_i − x_j) (their eq. 8), and
//   H_i = ½ K_i·n_i with n_i the angle-weighted vertex normal (Thürmer & Wüthrich 1998). Meyer
//   et al. take ½‖K_i‖ with the sign of K_i·n_i; the projection differs only by the tangential
//   part of K_i, which is discretisation error, and stays continuous through H = 0.
// - Gaussian curvature K_i = (2π − Σ_faces θ_i) / A_i (angle defect over the mixed area, their
//   eq. 9); Σ_i K_i A_i = 2π χ exactly on a closed mesh (discrete Gauss–Bonnet).
// - principal curvatures k1,2 = H ± sqrt(max(H² − K, 0)) (their eq. 10-11; the discriminant is
//   clamped at umbilics, where rounding makes it slightly negative).
// - principal directions from a least-squares curvature tensor (their section 5.3, with
//   G. Taubin's edge weights, "Estimating the Tensor of Curvature of a Surface from a
//   Polyhedral Approximation", ICCV 1995): the normal curvature along each edge,
//   κ_ij = 2 n_i·(x_i − x_j)/‖x_i − x_j‖², is fitted by d_ijᵀ B d_ij in the tangent plane, with
//   trace B = 2 H_i fixed and each edge weighted by the area of its two faces; the direction
//   of k1 is B's major eigenvector.
// Sign convention (the one of osteon::sim): with faces counter-clockwise seen from outside, a
// convex surface has positive curvature; a sphere of radius r gives H = 1/r, K = 1/r².
//
// Curvature is undefined (NaN, status != Interior) at vertices whose star is not a closed disk
// or is badly formed: boundary vertices, vertices on non-manifold edges or pinch points,
// vertices next to an inconsistently oriented edge and vertices of (numerically) zero-area
// faces. Summaries use only the defined vertices.
#pragma once

#include "osteon/core/diagnostic.h"
#include "osteon/core/mesh.h"
#include "osteon/metrics/selection.h"
#include "osteon/metrics/statistics.h"

#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace osteon::metrics {

/// Why a vertex has (or has not) a curvature, first matching condition in this order.
enum class CurvatureStatus : std::uint8_t {
  Interior = 0,             ///< defined: a closed fan of consistently oriented, non-degenerate faces
  Isolated,                 ///< no face uses the vertex
  Boundary,                 ///< on an edge used by one face only (a hole or the rim of an open scan)
  /// on an edge used by 3+ faces, or its faces form several fans (a pinch), or its closed fan
  /// has only two faces (a fold: the tip of two back-to-back copies of one triangle)
  NonManifold,
  InconsistentOrientation,  ///< on an edge that both of its faces walk the same way
  Degenerate,               ///< on a face of zero area (or one edge of zero length), or no tangent plane
};
std::string_view to_string(CurvatureStatus status);  ///< "interior", "boundary", ...

struct CurvatureOptions {
  /// Names the mesh in exception messages, e.g. "mesh 'tibia.ply'"; empty: "mesh".
  std::string name;
  /// Region mask (selection.h): the summaries, integrals and defined_area_mm2 cover the vertices
  /// of the selected faces only, each weighted by the part of its mixed area that lies in the
  /// selected faces (Meyer's per-triangle Voronoi/obtuse pieces), so the weights partition the
  /// region: Σ = its area. Per-vertex values are always those of the whole mesh (a vertex's
  /// curvature needs its whole star), and so are the status counts.
  IndexSelection faces;
};

struct CurvatureResult {
  // Per vertex (#V entries); NaN where status[i] != Interior.
  Eigen::VectorXd mean_curvature_per_mm;       ///< H = (k1 + k2)/2
  Eigen::VectorXd gaussian_curvature_per_mm2;  ///< K = k1 k2 (angle defect / mixed area)
  Eigen::VectorXd k1_per_mm;                   ///< larger principal curvature
  Eigen::VectorXd k2_per_mm;                   ///< smaller principal curvature
  Points3 direction1;   ///< #V×3 unit direction of k1 in the tangent plane (sign: largest |component| > 0)
  Points3 direction2;   ///< #V×3 unit direction of k2 = normal × direction1
  /// Mixed area of every vertex used by a face (0 for isolated ones), also where the curvature
  /// is undefined: Σ mixed_area_mm2 = surface area for any mesh without degenerate faces [mm²].
  Eigen::VectorXd mixed_area_mm2;
  Points3 normal;       ///< #V×3 angle-weighted unit normals (NaN for isolated vertices)
  std::vector<CurvatureStatus> status;  ///< #V

  std::int64_t n_defined = 0;  ///< vertices with status Interior
  std::int64_t n_isolated = 0, n_boundary = 0, n_non_manifold = 0, n_inconsistent = 0, n_degenerate = 0;

  /// Mixed-area-weighted summaries over the defined vertices (metrics::summarize: weighted
  /// Hazen quantiles); count 0 when no vertex is defined.
  ValueSummary mean_curvature_per_mm_summary;
  ValueSummary gaussian_curvature_per_mm2_summary;
  ValueSummary k1_per_mm_summary;
  ValueSummary k2_per_mm_summary;
  /// Σ K_i A_i over defined vertices [rad] (the angle defects): 2πχ on a closed mesh whose
  /// vertices are all defined.
  double total_gaussian_curvature = 0;
  /// Σ H_i A_i over defined vertices [mm]: 4πr for a sphere, 2π²R for a torus.
  double total_mean_curvature_mm = 0;
  double defined_area_mm2 = 0;  ///< Σ A_i over defined vertices [mm²]
  /// Under a region mask: vertices of the selected faces, and of those the defined ones whose
  /// values the summaries hold (both = the mesh's counts without a mask).
  std::int64_t n_selected_vertices = 0, n_selected_defined = 0;
  /// curvature.undefined_vertices (how many and why), curvature.none_defined,
  /// curvature.empty_selection (the region mask leaves no defined vertex: summaries count 0).
  Diagnostics diagnostics;
};

/// Per-vertex curvature by the estimator above.
/// Shapes: mesh.V #V×3 [mm], mesh.F #F×3. Complexity O(V + F log F); parallel over vertices
/// with identical results for any thread count (each vertex sums its faces in index order).
/// Accuracy: O(h²)-consistent for H on meshes whose vertices lie on a smooth surface with
/// regular (valence-6-like) stars; K is consistent on such meshes too but not on arbitrary
/// irregular ones (Xu 2004): pointwise values on real scans are estimates, integrals are exact.
/// Throws InvalidInput on non-finite coordinates or out-of-range indices (also of the mask).
CurvatureResult vertex_curvature(const TriMesh& mesh, const CurvatureOptions& options = {});

}  // namespace osteon::metrics
