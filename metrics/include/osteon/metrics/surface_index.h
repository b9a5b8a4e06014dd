// osteon::metrics: exact closest points and signed distances from query points to a triangle
// mesh, prepared once and queried many times (point-to-surface error, mesh-to-mesh deviation,
// landmark projection).
//
// Design (docs/metrics.md, "Point-to-surface distance"): a sparse grid of cubes lists, per cube,
// the triangles near it; queries near the surface are answered from their cube's list when a
// distance certificate proves the list complete, or from the lists of the few cubes their
// candidate ball overlaps; far queries search an Embree 3 BVH over the occupied cubes. These
// only cull candidate triangles: every distance, closest point and barycentric coordinate is
// computed in double from the recentred double vertices, so results equal a double-precision
// brute force over all triangles (to about 1e-12 of the mesh size). Embree and TBB stay inside
// src/surface_index.cpp.
#pragma once

#include "osteon/core/mesh.h"

#include <Eigen/Core>

#include <cstdint>
#include <memory>
#include <vector>

namespace osteon::metrics {

/// #Q×3 barycentric weights (w0, w1, w2) of a triangle's corners 0, 1, 2 (F(f, k)); each row
/// sums to 1 and the closest point is w0 V(F(f,0)) + w1 V(F(f,1)) + w2 V(F(f,2)). Unitless.
using Barycentrics = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
/// #Q face indices into F.
using FaceIndices = Eigen::Matrix<std::int32_t, Eigen::Dynamic, 1>;

/// The part of the closest triangle that holds the closest point. Edge k runs from corner k to
/// corner (k + 1) mod 3, excluding its end points; vertex k is corner k. A zero-area triangle is
/// treated as the segments between its corners (as a point if all corners coincide), so its
/// closest feature is always an edge or a vertex.
enum class ClosestFeature : std::uint8_t {
  Face = 0,  ///< interior of the triangle
  Edge0 = 1,
  Edge1 = 2,
  Edge2 = 3,
  Vertex0 = 4,
  Vertex1 = 5,
  Vertex2 = 6,
};

/// Why a signed distance is or is not defined. The sign uses the angle-weighted pseudo-normal
/// of the closest feature (Bærentzen & Aanæs 2005), which is proven correct only where the
/// surface around that feature is a consistently oriented 2-manifold of non-zero-area triangles.
enum class SignStatus : std::uint8_t {
  Defined = 0,
  Boundary = 1,      ///< the closest feature is, or touches, a boundary edge (open mesh)
  NonManifold = 2,   ///< it is or touches an edge used by 3+ faces, or a pinched vertex
  Inconsistent = 3,  ///< two faces around it walk their shared edge the same way
  Degenerate = 4,    ///< a zero-area triangle lies in its neighbourhood (no defined normal)
};

/// Per-query results of SurfaceIndex::closest; every vector has #Q entries unless noted.
struct ClosestPoints {
  Eigen::VectorXd distance_mm;        ///< unsigned distance to the closest point of the mesh [mm]
  /// Closest triangle; among triangles at the same distance (bitwise equal in double), the
  /// lowest index. Points at a shared edge or vertex therefore report the lowest-index face.
  FaceIndices face;
  std::vector<ClosestFeature> feature;  ///< where on `face` the closest point lies
  Barycentrics barycentric;           ///< #Q×3; 0 rows unless ClosestQueryOptions::barycentrics
  Points3 closest_mm;                 ///< #Q×3 closest points [mm]; 0 rows unless requested
  /// Positive on the side the faces point to (outside for an outward-oriented closed mesh, see
  /// SurfaceIndex::is_inward), negative on the other, 0 on the surface [mm]; |signed| ==
  /// distance. NaN where sign_status != Defined. Empty unless ClosestQueryOptions::signed_distance.
  Eigen::VectorXd signed_distance_mm;
  std::vector<SignStatus> sign_status;  ///< empty unless signed distances were requested
  std::int64_t n_sign_undefined = 0;    ///< entries of sign_status other than Defined
};

struct ClosestQueryOptions {
  bool barycentrics = true;     ///< fill ClosestPoints::barycentric
  bool closest_points = true;   ///< fill ClosestPoints::closest_mm
  /// Fill signed_distance_mm and sign_status. The edge analysis behind the signs (O(F), done
  /// once, thread-safe) is prepared by the first query of any kind: the search walks it too.
  bool signed_distance = false;
};

/// Closest-point queries against one triangle mesh.
///
/// Thread-safe: closest() may be called concurrently; it runs in parallel itself (TBB, honouring
/// tbb::global_control / the current arena) and its results are bit-identical for any thread
/// count, chunking or query order, because each answer is the exact lexicographic minimum of
/// (squared distance, face index) over all triangles: the grid and the BVH only skip triangles
/// that provably cannot be closer.
///
/// Degenerate triangles (zero area, or a repeated vertex index) are valid input: they are
/// treated as segments or points. Vertices not used by any face are ignored.
///
/// Known limitation: indices are int32 and Embree is single precision, so meshes must have
/// fewer than 2^31 faces and coordinates (after recentring on the bounding-box centre) well
/// inside float range; validation enforces |coordinate| < 1e15 mm.
class SurfaceIndex {
 public:
  /// Copies what it needs (the mesh may be destroyed afterwards) and builds the grid and BVH.
  /// Throws InvalidInput if the mesh fails osteon::validate, has no faces, or has coordinates
  /// beyond 1e15 mm; DependencyError if Embree fails.
  explicit SurfaceIndex(const TriMesh& mesh);
  ~SurfaceIndex();
  SurfaceIndex(SurfaceIndex&&) noexcept;
  SurfaceIndex& operator=(SurfaceIndex&&) noexcept;
  SurfaceIndex(const SurfaceIndex&) = delete;
  SurfaceIndex& operator=(const SurfaceIndex&) = delete;

  /// Closest point on the mesh for each row of `queries` (#Q×3 [mm], finite; #Q may be 0).
  /// Throws InvalidInput naming the first non-finite row.
  /// Complexity: O(Q log F) expected for points near the surface.
  ClosestPoints closest(const Eigen::Ref<const Points3>& queries,
                        const ClosestQueryOptions& options = {}) const;

  /// No boundary edge, no edge used by 3+ faces, at least one face without a repeated vertex
  /// index: the definition of MeshTopology::is_closed (osteon/core/topology.h), computed here
  /// from the same edge analysis the signs use (in parallel, once, on the first call). A closed mesh can still have undefined signs near pinched
  /// vertices, inconsistently oriented or zero-area faces (see SignStatus).
  bool is_closed() const;
  /// Closed (above) with a negative signed volume Σ a·(b×c)/6 over its faces (in double, on the
  /// recentred vertices): the faces point into the volume they enclose. closest() takes signs
  /// from the faces' orientation, so on such a mesh they are negative outside; point_to_surface
  /// flips them back (diagnostic `distance.inward_orientation`). Prepared with is_closed().
  bool is_inward() const;

  std::int64_t n_vertices() const;
  std::int64_t n_faces() const;
  /// Faces treated as segments or points (repeated index, or area below the flatness threshold
  /// of docs/metrics.md).
  std::int64_t n_degenerate_faces() const;
  BoundingBox bounding_box() const;  ///< of the referenced vertices [mm]

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace osteon::metrics
