// osteon: the combinatorial summary of a triangle mesh.
//
// Later modules call this to refuse what they cannot measure (an open mesh has no volume).
#pragma once

#include "osteon/core/mesh.h"

#include <cstdint>
#include <vector>

namespace osteon {

/// Counts and flags of a triangle mesh's combinatorics; see docs/core.md for each definition.
///
/// Edges are undirected vertex pairs {a,b} with a != b used by at least one face.
/// A boundary edge is used by exactly one face; a non-manifold edge by three or more.
/// A non-manifold vertex is one whose incident faces do not form a single edge-connected fan
/// (e.g. two cones touching at their tips). Degenerate faces (a repeated vertex index) are
/// counted and left out of every edge and vertex count.
struct MeshTopology {
  std::int64_t n_vertices = 0;             ///< rows of V
  std::int64_t n_referenced_vertices = 0;  ///< vertices used by at least one non-degenerate face
  std::int64_t n_isolated_vertices = 0;    ///< n_vertices - n_referenced_vertices
  std::int64_t n_faces = 0;                ///< rows of F
  std::int64_t n_edges = 0;                ///< distinct undirected edges
  std::int64_t n_boundary_edges = 0;
  std::int64_t n_boundary_loops = 0;       ///< closed walks covering the boundary edges
  std::int64_t n_non_manifold_edges = 0;
  std::int64_t n_non_manifold_vertices = 0;
  std::int64_t n_components = 0;           ///< face sets connected through shared vertices
  std::int64_t n_degenerate_faces = 0;     ///< faces with a repeated vertex index
  std::int64_t n_zero_area_faces = 0;      ///< distinct indices but (numerically) zero area
  std::int64_t n_duplicate_faces = 0;      ///< faces whose vertex set repeats an earlier face's
  std::int64_t n_inconsistent_edges = 0;   ///< manifold interior edges walked the same way by both faces
  std::int64_t euler_characteristic = 0;   ///< n_referenced_vertices - n_edges + (n_faces - n_degenerate_faces)

  bool is_closed = false;        ///< no boundary edge and no non-manifold edge (and at least one face)
  bool is_manifold = false;      ///< no non-manifold edge or vertex
  bool is_oriented = false;      ///< every manifold edge walked in opposite directions by its two faces
  /// Sum of component genera, defined only for closed oriented manifolds (otherwise -1 is never
  /// used: check has_genus). Each closed component c has genus (2 - chi_c) / 2.
  bool has_genus = false;
  std::int64_t genus = 0;

  /// Vertex index chains of each boundary loop (first vertex not repeated at the end),
  /// at most `max_reported_loops` of them, longest first.
  std::vector<std::vector<std::int32_t>> boundary_loops;
};

struct TopologyOptions {
  /// A face counts as zero-area when its doubled area |(b-a)×(c-a)| is at most this [mm^2].
  double zero_area_tolerance_mm2 = 0.0;
  /// How many boundary loops to return as vertex chains (counts are always complete).
  std::size_t max_reported_loops = 16;
};

/// Computes the summary in O(F log F). Indices must be valid (call validate first): throws
/// InvalidInput on an out-of-range index.
MeshTopology mesh_topology(const TriMesh& mesh, const TopologyOptions& options = {});

}  // namespace osteon
