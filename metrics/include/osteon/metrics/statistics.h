// osteon::metrics: summary statistics of distances and other per-element values.
//
// One definition everywhere (docs/metrics.md): quantiles are Hazen's (Hyndman & Fan 1996,
// type 5; numpy.quantile(..., method="hazen")), which generalises to weights, so that the
// area-weighted statistics of a surface and the plain statistics of a point set mean the same
// thing. Sums run in index order with Neumaier compensation: the result does not depend on how
// the values were computed in parallel.
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <optional>
#include <vector>

namespace osteon::metrics {

/// Summary of a sample x_i with optional weights w_i >= 0 (all 1 when absent); every value is
/// in the unit of x. With W = Σw: mean = Σw x / W, sd = sqrt(Σw (x − mean)² / W) (population
/// form: the sample is the whole surface or scan, not a draw from it), rms = sqrt(Σw x² / W).
struct ValueSummary {
  std::int64_t count = 0;   ///< values summarised (weight > 0)
  double total_weight = 0;  ///< W; equals count when unweighted
  double min = 0, max = 0, mean = 0, sd = 0, rms = 0;
  double p05 = 0, p25 = 0, median = 0, p75 = 0, p90 = 0, p95 = 0, p99 = 0;
};

/// Weighted Hazen quantile of `values` at probability p in [0, 1]: sort the values, give value k
/// the plotting position (S_k − w_k/2)/W where S_k is the cumulative weight, and interpolate
/// linearly between positions (clamped at the ends). Unweighted, this is (k − 0.5)/n.
/// Throws InvalidInput for p outside [0, 1], a negative or non-finite weight, or NaN values.
double quantile(const Eigen::Ref<const Eigen::VectorXd>& values, double p,
                const Eigen::VectorXd* weights = nullptr);

/// quantile() at every p of `ps`, from one sort (unit weights: one radix select).
std::vector<double> quantiles(const Eigen::Ref<const Eigen::VectorXd>& values, const std::vector<double>& ps,
                              const Eigen::VectorXd* weights = nullptr);

/// Throws InvalidInput on NaN/Inf values, negative or non-finite weights, or a weight vector of
/// the wrong size. An empty sample (or zero total weight) gives count 0 and zeros elsewhere.
ValueSummary summarize(const Eigen::Ref<const Eigen::VectorXd>& values, const Eigen::VectorXd* weights = nullptr);

struct DistanceStatisticsOptions {
  /// "Share within t": the weight fraction of distances <= t, for each t [mm]; each > 0.
  std::vector<double> tolerances_mm = {0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0};
  /// Distances above this are outliers: left out of every statistic below and counted in
  /// n_excluded (reported, never silent) [mm]; unset: nothing is excluded.
  std::optional<double> max_distance_mm;
  /// Histogram of the included distances: `histogram_bins` equal bins on [0, histogram_max_mm]
  /// (default: the largest included distance); the last bin is closed on the right.
  int histogram_bins = 40;
  std::optional<double> histogram_max_mm;
};

struct Histogram {
  std::vector<double> edges_mm;          ///< bins + 1 increasing edges
  std::vector<std::int64_t> counts;      ///< values per bin
  std::vector<double> weight_fractions;  ///< weight per bin / total weight
};

/// Statistics of unsigned distances d_i >= 0 (and optionally their signed versions s_i with
/// |s_i| = d_i), all in mm. `summary.max` is the one-sided Hausdorff distance of the included
/// set; bias (mean signed distance) is reported when signed values are given.
struct DistanceStatistics {
  ValueSummary summary;                        ///< of the included distances [mm]
  std::optional<double> mean_signed_mm;        ///< Σ w s / W over included values with a defined sign
  std::optional<double> sd_signed_mm;
  std::int64_t n_signed = 0;                   ///< included values whose sign is defined
  std::int64_t n_excluded = 0;                 ///< distances above max_distance_mm
  double excluded_weight_fraction = 0;         ///< their share of the total weight
  std::optional<double> max_distance_mm;       ///< the cut-off used
  std::vector<double> tolerances_mm;
  std::vector<double> share_within;            ///< per tolerance, weight fraction with d <= t
  Histogram histogram;
};

/// @param distances_mm #n unsigned distances (>= 0, finite)
/// @param signed_mm    nullptr, or #n signed distances; entries whose sign is undefined are
///                     NaN and are left out of the signed statistics only
/// @param weights      nullptr, or #n weights >= 0 (e.g. the area each surface sample stands for)
DistanceStatistics distance_statistics(const Eigen::Ref<const Eigen::VectorXd>& distances_mm,
                                       const Eigen::VectorXd* signed_mm = nullptr,
                                       const Eigen::VectorXd* weights = nullptr,
                                       const DistanceStatisticsOptions& options = {});

}  // namespace osteon::metrics
