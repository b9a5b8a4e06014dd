// osteon::metrics: surface area, enclosed volume, volume centroid and inertia of a triangle mesh.
//
// Definitions (docs/metrics.md, "Measurements"): the solid is the region a closed, consistently
// and outward oriented triangle surface bounds, with unit density. Volume, first and second
// moments are integrated exactly over that polyhedron with the divergence theorem, following
// D. Eberly, "Polyhedral Mass Properties (Revisited)", Geometric Tools 2002 (a specialisation of
// B. Mirtich, "Fast and Accurate Computation of Polyhedral Mass Properties", J. Graphics Tools
// 1(2), 1996, to triangles). Everything is accumulated in double after recentring on the
// bounding-box centre and summed with Neumaier compensation in face order: bone scans sit
// 100-1000 mm from their origin, where the origin-based signed-tetrahedron sum cancels badly
// (STYLE.md A2, B7).
#pragma once

#include "osteon/core/diagnostic.h"
#include "osteon/core/mesh.h"
#include "osteon/core/topology.h"
#include "osteon/metrics/selection.h"

#include <Eigen/Core>

#include <array>
#include <optional>
#include <string>
#include <string_view>

namespace osteon::metrics {

/// Sum of the triangle areas ½‖(b−a)×(c−a)‖ of every face [mm²], Neumaier-compensated in face
/// order. Defined for any mesh (open, non-manifold, with degenerate faces, which add 0).
/// Throws InvalidInput on non-finite coordinates or out-of-range indices.
double surface_area_mm2(const TriMesh& mesh);

/// Area of the faces `faces` selects (a region mask, selection.h) [mm²]: Σ of their triangle
/// areas, each selected face once (however often it is listed), Neumaier-compensated in face
/// order. An empty selection gives 0. Throws InvalidInput as surface_area_mm2, or for an index
/// out of range ("metrics::surface_area_mm2: faces.restrict_to holds index ...").
double surface_area_mm2(const TriMesh& mesh, const IndexSelection& faces);

/// Volume properties of a closed, outward-oriented surface (unit density, so "mass" is volume).
struct VolumeProperties {
  double volume_mm3 = 0;                            ///< V = ∫ dV > 0
  Eigen::Vector3d centroid_mm = Eigen::Vector3d::Zero();  ///< c = ∫ x dV / V
  /// Inertia tensor about the centroid, unit density: I = ∫ (‖r‖² 1 − r rᵀ) dV with r = x − c
  /// [mm⁵]. Symmetric positive (semi)definite; multiply by a density [kg/mm³] for kg·mm².
  Eigen::Matrix3d inertia_mm5 = Eigen::Matrix3d::Zero();
  /// Eigenvalues of inertia_mm5 in ascending order: the first is the moment about the axis
  /// along which the solid is longest (the long axis of a long bone).
  Eigen::Vector3d principal_moments_mm5 = Eigen::Vector3d::Zero();
  /// Column k is the unit principal axis of principal_moments_mm5[k]. Signs (STYLE.md B8):
  /// each axis a is oriented so that the third central moment ∫ ((x − c)·a)³ dV is positive;
  /// where the solid is (numerically) symmetric along a (|skewness| < 1e-6, see
  /// axis_skewness) the component of a with the largest magnitude is made positive instead
  /// (lowest index on ties); finally the third column is negated if needed so that det = +1.
  /// Axes of equal moments (a sphere, the two transverse axes of a cylinder) are any
  /// orthonormal basis of their eigenspace: only the moments are meaningful there.
  Eigen::Matrix3d principal_axes = Eigen::Matrix3d::Identity();
  /// Skewness of the solid along each final axis, ∫ u³ dV / (V σ³) with u = (x − c)·a_k and
  /// σ² = ∫ u² dV / V (dimensionless). Negative only for the third axis after the det flip.
  Eigen::Vector3d axis_skewness = Eigen::Vector3d::Zero();
  /// True where the axis sign came from the skewness, false where the fallback rule was used.
  std::array<bool, 3> axis_sign_from_skewness{false, false, false};
};

/// Why a volume is not reported. Checked in this order; the reason text names every problem found.
enum class VolumeStatus {
  Defined,                  ///< closed, edge-manifold, consistently oriented, positive volume
  Empty,                    ///< no non-degenerate face
  Open,                     ///< boundary edges (holes): the surface bounds no region
  NonManifold,              ///< edges used by 3 or more faces (e.g. back-to-back duplicate faces)
  InconsistentOrientation,  ///< neighbouring faces wound in opposite senses
  InwardOrientation,        ///< consistently oriented but inward: the signed volume is negative
  ZeroVolume,               ///< closed and oriented but encloses nothing (e.g. only flat "pillows")
};

struct MassPropertiesOptions {
  /// Names the mesh in exception messages, e.g. "mesh 'tibia.ply'"; empty: "mesh".
  std::string name;
  /// Must select every face. Volume, centroid and inertia belong to the solid a closed surface
  /// bounds; a face subset (a region) bounds none, so mass_properties refuses a region mask
  /// (InvalidInput) rather than report the volume of an open patch. A region's area is
  /// surface_area_mm2(mesh, faces).
  IndexSelection faces;
};

struct MassProperties {
  double area_mm2 = 0;  ///< surface_area_mm2(mesh); always defined
  /// Centre of the bounding box of the vertices used by faces: the point every integral is
  /// accumulated about (any point gives the same exact result; a central one keeps the
  /// floating-point sums free of cancellation) [mm].
  Eigen::Vector3d reference_point_mm = Eigen::Vector3d::Zero();
  /// The divergence-theorem volume Σ_f det(a−o, b−o, c−o)/6 [mm³], defined when the mesh is
  /// closed, edge-manifold and consistently oriented, whichever way it faces: negative means
  /// every face is wound inward (clockwise seen from outside). Flipping every face negates it.
  std::optional<double> signed_volume_mm3;
  /// Defined only when status == VolumeStatus::Defined.
  std::optional<VolumeProperties> volume;
  VolumeStatus status = VolumeStatus::Empty;
  /// Empty when defined; otherwise one sentence for reports, e.g.
  /// "volume undefined: mesh is not closed (3 boundary loops, 117 boundary edges)".
  std::string reason;
  MeshTopology topology;    ///< mesh_topology(mesh) as used for the decision
  /// Codes: volume.empty, volume.open, volume.non_manifold, volume.inconsistent_orientation,
  /// volume.inward, volume.zero (why it is undefined, same text as `reason`), and warnings that
  /// leave a volume defined: mesh.duplicate_faces, mesh.degenerate_faces,
  /// mesh.non_manifold_vertices (surfaces touching at a point: the volume is still the sum of
  /// the parts) and volume.negative_component (a closed component with negative signed volume:
  /// a cavity if it lies inside another component, otherwise a flipped shell).
  Diagnostics diagnostics;
};

/// Area, and for closed, consistently outward-oriented meshes volume, centroid, inertia and
/// principal axes. Open, non-manifold or inconsistently oriented meshes are not an error: the
/// result carries the area, an empty `volume`, the status and a reason naming the defect
/// counts (boundary loops and edges, non-manifold edges, inconsistent edges).
/// Shapes: mesh.V #V×3 [mm], mesh.F #F×3. Complexity O(F log F) (the topology check).
/// Throws InvalidInput on non-finite coordinates or out-of-range indices, or a region mask in
/// options.faces.
MassProperties mass_properties(const TriMesh& mesh, const MassPropertiesOptions& options = {});

std::string_view to_string(VolumeStatus status);  ///< "defined", "empty", "open", ...

}  // namespace osteon::metrics
