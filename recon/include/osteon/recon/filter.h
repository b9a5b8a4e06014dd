// osteon::recon: statistical outlier removal, the first step of the filter stage of the
// reconstruction pipeline (issue 4, stage 3).
//
// Rusu, Marton, Blodow, Dolha & Beetz 2008 (Robotics and Autonomous Systems 56(11)), as PCL's
// StatisticalOutlierRemoval: for every point p_i the mean distance d_i to its k nearest other
// points; with m and s the mean and the (sample, n - 1) standard deviation of the d_i over the
// cloud, the points with d_i > m + alpha s are removed. docs/recon.md ("Filter: statistical
// outlier removal") gives the defaults and the numbers measured on virtual scans.
#pragma once

#include <cstdint>
#include <vector>

#include "osteon/core/mesh.h"

namespace osteon::recon {

/// Every parameter of remove_statistical_outliers(); check_options() enforces the ranges.
struct OutlierOptions {
  /// Neighbours per point (the point itself not counted; PCL's mean_k); >= 1 and < the number of
  /// points. 16 covers a disc of about 2.3 point spacings on a surface sample.
  int k = 16;
  /// Points whose mean neighbour distance exceeds mean + alpha * SD of that statistic over the
  /// cloud are removed (PCL's stddev_mul_thresh); a finite number >= 0.
  double alpha = 3.0;
};

/// Throws InvalidInput naming the first option out of range, e.g.
/// "OutlierOptions::k must be an integer >= 1, got 0".
void check_options(const OutlierOptions& options);

/// What remove_statistical_outliers() did.
struct OutlierResult {
  /// Indices of the kept input points, ascending (input order).
  std::vector<std::int64_t> kept;
  /// The kept points (positions, normals, colours and scalar fields of the input, same order).
  PointCloud cloud;
  /// #n_input: mean distance of each input point to its k nearest other points [mm].
  std::vector<double> mean_distance_mm;
  double statistic_mean_mm = 0;  ///< m: mean of mean_distance_mm over the cloud [mm]
  double statistic_sd_mm = 0;    ///< s: its sample standard deviation (n - 1) [mm]
  double threshold_mm = 0;       ///< m + alpha s [mm]; points with d_i > threshold are removed
  std::int64_t n_input = 0;
  std::int64_t n_kept = 0;
  std::int64_t n_removed = 0;
  double time_s = 0;  ///< wall clock [s] (the only non-deterministic field)
};

/// Removes the statistical outliers of a cloud (Rusu et al. 2008).
///
/// @param cloud #P×3 positions [mm]; normals, colours and scalar fields are carried along.
/// Deterministic, whatever the thread count (per-point statistics in parallel, each from the
/// k nearest distances only, so ties between equidistant neighbours cannot change it; the sums
/// over the cloud run serially in index order). Throws InvalidInput for an empty cloud,
/// non-finite coordinates, attributes of the wrong size, and bad options (k >= the number of
/// points included).
/// Complexity: O(n log n) to build the k-d tree, O(n k log n) for the queries.
OutlierResult remove_statistical_outliers(const PointCloud& cloud, const OutlierOptions& options = {});

}  // namespace osteon::recon
