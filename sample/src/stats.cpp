// The report's Stats (stats.h) on top of metrics::distance_statistics.
#include "osteon/sample/stats.h"

#include <algorithm>
#include <cmath>

#include "osteon/metrics/statistics.h"

namespace osteon::sample {

Stats make_stats(const Eigen::VectorXd& d, const Eigen::VectorXd* s, const Eigen::VectorXd* w,
                 const StatsOptions& options) {
  metrics::DistanceStatisticsOptions o;
  o.tolerances_mm = options.within_mm;
  o.max_distance_mm = options.cut_off_mm;
  o.histogram_bins = options.histogram_bins;
  const metrics::DistanceStatistics ds = metrics::distance_statistics(d, s, w, o);
  Stats st;
  st.count = ds.summary.count;
  st.mean = ds.summary.mean;
  st.rms = ds.summary.rms;
  st.sd = ds.summary.sd;
  st.median = ds.summary.median;
  st.p90 = ds.summary.p90;
  st.p95 = ds.summary.p95;
  st.p99 = ds.summary.p99;
  st.max = ds.summary.max;
  st.mean_signed = ds.mean_signed_mm;
  st.cut_off_mm = ds.max_distance_mm;
  st.cut_off_count = ds.n_excluded;
  st.within_mm = ds.tolerances_mm;
  st.within_share = ds.share_within;

  // The kept values (inside the cut-off, weight > 0), as distance_statistics keeps them.
  const Eigen::Index n = d.size();
  std::vector<Eigen::Index> kept;
  kept.reserve(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) {
    if (options.cut_off_mm && d[i] > *options.cut_off_mm) continue;
    if (w && !((*w)[i] > 0)) continue;
    kept.push_back(i);
  }
  const int bins = options.histogram_bins;
  if (s) {
    double m = 0;
    for (Eigen::Index i : kept)
      if (std::isfinite((*s)[i])) m = std::max(m, std::abs((*s)[i]));
    if (m == 0) m = 1e-3;  // all zero (or no sign): one symmetric bin range still drawable
    st.histogram_edges_mm.resize(static_cast<std::size_t>(bins) + 1);
    for (int k = 0; k <= bins; ++k)
      st.histogram_edges_mm[static_cast<std::size_t>(k)] = -m + 2 * m * k / bins;
    st.histogram_counts.assign(static_cast<std::size_t>(bins), 0);
    for (Eigen::Index i : kept) {
      const double v = (*s)[i];
      if (!std::isfinite(v)) continue;
      int k = static_cast<int>(std::floor((v + m) / (2 * m) * bins));
      k = std::clamp(k, 0, bins - 1);  // the last bin is closed on the right
      ++st.histogram_counts[static_cast<std::size_t>(k)];
    }
  } else {
    st.histogram_edges_mm = ds.histogram.edges_mm;
    st.histogram_counts = ds.histogram.counts;
  }

  // 101 weighted Hazen quantiles of the kept |d| (metrics' definition, one sort).
  Eigen::VectorXd kept_d(static_cast<Eigen::Index>(kept.size())), kept_w(kept_d.size());
  for (std::size_t k = 0; k < kept.size(); ++k) {
    kept_d[static_cast<Eigen::Index>(k)] = d[kept[k]];
    kept_w[static_cast<Eigen::Index>(k)] = w ? (*w)[kept[k]] : 1.0;
  }
  for (int q = 0; q <= 100; ++q) st.quantile_p.push_back(q / 100.0);
  st.quantile_value_mm = metrics::quantiles(kept_d, st.quantile_p, w ? &kept_w : nullptr);
  return st;
}

}  // namespace osteon::sample
