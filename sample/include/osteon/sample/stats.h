// osteon::sample: the report's distance statistics ("Stats" of report.json): the summary of
// osteon::metrics (distance_statistics: Hazen quantiles, population SD, cut-off), the signed
// histogram and the 101-point cumulative curve of the absolute distance.
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <optional>
#include <vector>

namespace osteon::sample {

struct StatsOptions {
  std::vector<double> within_mm = {0.05, 0.1, 0.25, 0.5, 1.0};
  std::optional<double> cut_off_mm;  ///< distances beyond are excluded and counted
  int histogram_bins = 40;
};

struct Stats {
  std::int64_t count = 0;  ///< values summarised (after the cut-off)
  double mean = 0, rms = 0, sd = 0, median = 0, p90 = 0, p95 = 0, p99 = 0, max = 0;  ///< of |d| [mm]
  std::optional<double> mean_signed;  ///< weighted mean of the signed values (signed input only)
  std::optional<double> cut_off_mm;
  std::int64_t cut_off_count = 0;
  std::vector<double> within_mm, within_share;
  /// Signed input: equal bins on [-m, m], m the largest |s| kept; else on [0, max].
  std::vector<double> histogram_edges_mm;
  std::vector<std::int64_t> histogram_counts;
  std::vector<double> quantile_p;         ///< 0, 0.01, ..., 1
  std::vector<double> quantile_value_mm;  ///< weighted Hazen quantiles of |d| (metrics::quantile)
};

/// Stats of unsigned distances `d` (>= 0) with optional signed values `s` (|s| = d, NaN where
/// the sign is undefined) and weights `w` (areas). Throws InvalidInput as
/// metrics::distance_statistics does.
Stats make_stats(const Eigen::VectorXd& d, const Eigen::VectorXd* s, const Eigen::VectorXd* w, const StatsOptions& options);

}  // namespace osteon::sample
