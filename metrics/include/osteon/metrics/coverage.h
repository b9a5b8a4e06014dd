// osteon::metrics: surface-to-scan distance (the reverse direction of point-to-surface error):
// how much of a reconstructed surface the scan supports, and the symmetric Hausdorff distance
// between a scan and a surface.
//
// The surface is sampled by sample_surface (surface_sampling.h: every vertex, points along every
// edge and inside every face, each with the area it stands for) and each sample is sent to its
// nearest scan point through a k-d tree (PointIndex). Definitions in docs/metrics.md, "Surface
// sampling, coverage and mesh deviation".
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <vector>

#include "osteon/core/diagnostic.h"
#include "osteon/core/mesh.h"
#include "osteon/metrics/point_index.h"
#include "osteon/metrics/selection.h"
#include "osteon/metrics/statistics.h"
#include "osteon/metrics/surface_sampling.h"

namespace osteon::metrics {

struct SurfaceToScanOptions {
  SurfaceSamplingOptions sampling;  ///< sample spacing on the surface (default 0.25 mm)
  /// Radii r [mm] at which coverage is reported, each finite and > 0, at least one. A surface
  /// point is supported at r when a scan point lies within r of it. The default 0.5 mm is several
  /// times the point spacing of the source paper's scans (6.7 million points on a 36,800 mm^2
  /// tibia: about 0.07 mm) plus their 35 micron noise, and small against the millimetre-scale
  /// surface a reconstruction invents where the scanner could not see. Choose r above the scan's
  /// own spacing (sparser simulated scans need more), or well-scanned surface between scan lines
  /// counts as unsupported.
  std::vector<double> coverage_radii_mm = {0.5};
  /// Tolerances, cut-off and histogram of the area-weighted distance statistics (statistics.h).
  /// The cut-off applies to those statistics only, never to coverage.
  DistanceStatisticsOptions statistics;
  /// Region mask (selection.h): coverage, statistics and max_mm over the selected faces only,
  /// each sample weighted by the area those faces give it (sample_subset), so the numbers are
  /// those of the region as if its faces were sampled alone; area_mm2 is the region's area.
  /// The per-vertex and per-face outputs still cover the whole surface.
  IndexSelection faces;
};

/// Coverage at one radius. With d(x) the distance from surface point x to the nearest scan point,
/// A the surface area and w_s, d_s the weight and distance of sample s:
/// covered_fraction = Σ_{s: d_s <= r} w_s / A, the lattice estimate of |{x : d(x) <= r}| / A.
struct Coverage {
  double radius_mm = 0;
  double covered_fraction = 0;      ///< in [0, 1]; NaN for a surface of zero area
  double covered_area_mm2 = 0;      ///< Σ_{d_s <= r} w_s
  double unsupported_area_mm2 = 0;  ///< Σ_{d_s > r} w_s: surface no scan point supports
};

struct SurfaceToScanResult {
  std::vector<Coverage> coverage;   ///< one per coverage radius, in the order given
  /// Area-weighted statistics of d_s (weights w_s): mean, RMS, quantiles... (statistics.h).
  DistanceStatistics statistics;
  /// max_s d_s over every sample (zero-weight ones too) [mm]: the sampled one-sided Hausdorff
  /// distance surface -> scan. It is a lower bound of the true max_x d(x), and
  /// max_mm <= max_x d(x) <= max_upper_bound_mm = max_mm + samples.covering_radius_mm
  /// (d is 1-Lipschitz and every surface point is within the covering radius of a sample).
  double max_mm = 0;
  double max_upper_bound_mm = 0;
  std::int32_t farthest_sample = -1;  ///< row of samples.P where max_mm is reached (lowest row)
  double area_mm2 = 0;                  ///< of the surface, or of the selected faces [mm^2]
  /// #S: the sample lies on a selected face (all true without a region mask).
  std::vector<bool> included;
  std::int64_t n_included = 0;
  SurfaceSamples samples;
  Eigen::VectorXd sample_distance_mm;   ///< #S d_s [mm]
  Eigen::VectorXi sample_nearest_point; ///< #S row of the nearest scan point (lowest on ties)
  Eigen::VectorXd vertex_distance_mm;   ///< #V distance at each mesh vertex, NaN if unreferenced
  Eigen::VectorXd face_max_distance_mm; ///< #F max of d over the face's lattice nodes
  /// #F × #radii: fraction of each face's area unsupported at each radius (face_mean of the
  /// indicator d_s > r), for labelling surface that no scan point supports.
  Eigen::MatrixXd face_unsupported_fraction;
  /// e.g. "coverage.zero_area"; "coverage.empty_selection" when the mask selects no face:
  /// statistics count 0, max_mm and covered_fraction NaN.
  Diagnostics diagnostics;
};

/// Surface-to-scan distance and coverage of `surface` (#V×3 mm, #F×3) by the points of `scan`.
/// Throws InvalidInput for an invalid mesh, a mesh without faces, an empty scan, or bad options
/// (the message names the option and its value).
/// Complexity: O(S log P) for S samples and P scan points, parallel; deterministic.
SurfaceToScanResult surface_to_scan(const TriMesh& surface, const PointIndex& scan,
                                    const SurfaceToScanOptions& options = {});
/// \overload building the index of `scan_points` (#P×3 mm) first.
SurfaceToScanResult surface_to_scan(const TriMesh& surface, const Eigen::Ref<const Points3>& scan_points,
                                    const SurfaceToScanOptions& options = {});

/// Symmetric Hausdorff distance between a scan (a point set P) and a surface S:
/// H = max(max_{p in P} d(p, S), max_{x in S} d(x, P)).
/// The first term is exact (closest point on the triangles, SurfaceIndex); the second is sampled,
/// so H lies in [hausdorff_mm, hausdorff_upper_bound_mm], the interval being at most the
/// sampling's covering radius wide. Outliers in the scan decide the first term: clean the scan,
/// or read a high quantile instead, when a single stray point should not count.
struct ScanSurfaceHausdorff {
  double scan_to_surface_mm = 0;          ///< max_p d(p, S), exact [mm]
  std::int32_t farthest_scan_point = -1;  ///< row of the scan where it is reached (lowest row)
  double surface_to_scan_mm = 0;          ///< sampled max_x d(x, P), a lower bound [mm]
  double surface_to_scan_upper_bound_mm = 0;
  double hausdorff_mm = 0;                ///< max of scan_to_surface_mm and surface_to_scan_mm
  double hausdorff_upper_bound_mm = 0;    ///< max of scan_to_surface_mm and the upper bound
  double covering_radius_mm = 0;          ///< of the surface sampling
};

/// Computes both sides (builds a SurfaceIndex and a PointIndex). Throws InvalidInput for an empty
/// scan, a non-finite point, an invalid or face-less mesh or a bad spacing; DependencyError on an
/// Embree failure.
ScanSurfaceHausdorff scan_surface_hausdorff(const Eigen::Ref<const Points3>& scan_points, const TriMesh& surface,
                                            const SurfaceSamplingOptions& sampling = {});
/// \overload combining results already computed: the per-point distances of point_to_surface
/// (#P, every point, before any cut-off) and a surface_to_scan result for the same scan.
ScanSurfaceHausdorff scan_surface_hausdorff(const Eigen::Ref<const Eigen::VectorXd>& scan_to_surface_distance_mm,
                                            const SurfaceToScanResult& surface_to_scan);

}  // namespace osteon::metrics
