// osteon::recon: screened Poisson surface reconstruction, the fourth stage of the reconstruction
// pipeline (issue 4).
//
// Kazhdan & Hoppe 2013 ("Screened Poisson surface reconstruction", ACM TOG 32(3)): the indicator
// function of the solid is the solution of a screened Poisson equation whose right-hand side is
// the divergence of the splatted normal field, discretised on an adaptive octree of the given
// depth; the surface is its level set at the mean value over the samples. The engine is
// Kazhdan's own implementation as shipped in Debian's Open3D 0.16 C++ library (why this one,
// and what it costs: docs/recon.md "Poisson reconstruction"); the choice stays behind
// reconstruct_poisson().
//
// The surface is never trimmed (trimming by density opens it): every vertex is labelled with
// its distance to the nearest scan sample, and the vertices farther than a threshold are
// "unsupported", the surface Poisson invented where the scanner saw nothing.
#pragma once

#include <cstddef>

#include "osteon/core/diagnostic.h"
#include "osteon/core/mesh.h"

namespace osteon::recon {

/// Every parameter of reconstruct_poisson(); check_options() enforces the ranges.
struct PoissonOptions {
  /// Maximum octree depth; in [2, 16]. The finest cells are (scale * the cloud's largest
  /// bounding-box extent) / 2^depth wide: for a 400 mm tibia at depth 10, 0.43 mm.
  int depth = 10;
  /// Side of the reconstruction cube over the largest bounding-box extent of the cloud
  /// (Kazhdan's --scale); a finite number >= 1.
  double scale = 1.1;
  /// Place iso-vertices by linear interpolation of the indicator along each cell edge (true), or
  /// by Kazhdan's default fit of the B-spline values (false).
  bool linear_fit = false;
  /// Worker threads: 0 = all cores. Only threads == 1 makes the Poisson solve bit-identical from
  /// run to run (see `deterministic`); the support labelling is deterministic for any count.
  int threads = 0;
  /// true: Kazhdan's solver runs on one thread whatever `threads` says, so that the mesh is
  /// bit-identical for every run and every thread count (Open3D's multi-threaded path sums the
  /// iso-value and emits vertices in thread order; docs/recon.md). false: it runs on `threads`
  /// threads, faster, and vertex positions vary by float rounding (~1e-6 of the cube) and the
  /// vertex and face order from run to run.
  bool deterministic = true;
  /// A vertex farther than this from every scan sample is "unsupported" [mm]; a finite number
  /// >= 0. 0 = automatic: max(4 * the median nearest-neighbour spacing of the cloud, 1.5 * the
  /// finest cell width), i.e. a few sample spacings, and never less than the surface's own
  /// discretisation (an iso-vertex can sit half a cell diagonal away from every sample).
  double unsupported_distance_mm = 0;
};

/// Throws InvalidInput naming the first option out of range, e.g.
/// "PoissonOptions::depth must be an integer in [2, 16], got 1".
void check_options(const PoissonOptions& options);

/// What reconstruct_poisson() made.
struct PoissonResult {
  /// The surface: closed, manifold, consistently oriented, faces counter-clockwise seen from
  /// outside. Vertex normals are left empty; vertex scalars:
  ///   "support_distance_mm": distance to the nearest input point [mm];
  ///   "unsupported": 1 where support_distance_mm > unsupported_distance_mm, else 0.
  TriMesh mesh;
  std::size_t unsupported_vertices = 0;
  /// Area of the faces whose three vertices are all unsupported over the total area; in [0, 1].
  double unsupported_area_share = 0;
  double unsupported_distance_mm = 0;  ///< the threshold actually used [mm]
  double area_mm2 = 0;                 ///< total surface area [mm^2]
  double median_spacing_mm = 0;        ///< median nearest-neighbour distance of the input [mm]
  double cell_width_mm = 0;            ///< finest octree cell: scale * extent / 2^depth [mm]
  /// Depth and scale of the surface returned: options.depth and options.scale, unless the surface
  /// left the cube (it must close over an unsampled region reaching beyond the samples' box); then
  /// the cube was doubled and the depth raised by one (same cell width), at most twice, with a
  /// "recon.poisson.cube_enlarged" diagnostic.
  int depth_used = 0;
  double scale_used = 0;
  std::size_t n_input_points = 0;
  std::size_t n_components = 0;        ///< connected components of the mesh
  std::size_t n_removed_faces = 0;     ///< degenerate faces dropped from the engine's output
  int engine_threads = 0;              ///< threads the Poisson solver actually ran on
  double solve_seconds = 0;            ///< the engine's wall time [s]
  /// Support labelling after the engine [s]. In the deterministic mode with threads > 1 the
  /// k-d tree of the input and the median spacing are built beside the engine and not counted.
  double label_seconds = 0;
  double seconds = 0;                  ///< whole call, wall time [s] (the only non-deterministic fields)
  Diagnostics diagnostics;
};

/// Reconstructs a closed surface from an oriented cloud (Kazhdan & Hoppe 2013).
///
/// @param oriented_cloud #P×3 positions [mm] with #P×3 outward unit normals (their lengths are
///   ignored; zero normals are skipped by the engine). Colours and scalars are not used.
/// Throws InvalidInput for a cloud without normals, with fewer than 10 points, with non-finite
/// coordinates or normals, of zero extent, or for bad options; DependencyError when the engine
/// fails or returns a surface that is not closed and manifold (never silently an open mesh).
/// Deterministic with options.deterministic (the default), whatever options.threads.
PoissonResult reconstruct_poisson(const PointCloud& oriented_cloud, const PoissonOptions& options = {});

}  // namespace osteon::recon
