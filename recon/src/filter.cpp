#include "osteon/recon/filter.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <string>

#include "detail/kd_tree.h"
#include "osteon/core/error.h"
#include "osteon/core/validate.h"

namespace osteon::recon {
namespace {

using Clock = std::chrono::steady_clock;

std::string number(double value) {
  std::string text = std::to_string(value);
  if (text.find('.') != std::string::npos) {
    text.erase(text.find_last_not_of('0') + 1);
    if (text.back() == '.') text.pop_back();
  }
  return text;
}

}  // namespace

void check_options(const OutlierOptions& o) {
  if (o.k < 1) throw InvalidInput("OutlierOptions::k must be an integer >= 1, got " + std::to_string(o.k));
  if (!(std::isfinite(o.alpha) && o.alpha >= 0))
    throw InvalidInput("OutlierOptions::alpha must be a finite number >= 0, got " + number(o.alpha));
}

OutlierResult remove_statistical_outliers(const PointCloud& cloud, const OutlierOptions& o) {
  const Clock::time_point start = Clock::now();
  check_options(o);
  validate(cloud, "recon::remove_statistical_outliers: cloud");
  const std::int64_t n = cloud.n_points();
  if (n == 0) throw InvalidInput("recon::remove_statistical_outliers: the cloud is empty (0 points)");
  if (static_cast<std::int64_t>(o.k) >= n) {
    throw InvalidInput("recon::remove_statistical_outliers: OutlierOptions::k = " + std::to_string(o.k) +
                       " needs more than k points, the cloud has " + std::to_string(n));
  }
  if (n > static_cast<std::int64_t>(UINT32_MAX))
    throw InvalidInput("recon::remove_statistical_outliers: more than 2^32 - 1 points");

  OutlierResult r;
  r.n_input = n;
  std::vector<std::int64_t> rows(static_cast<std::size_t>(n));
  std::iota(rows.begin(), rows.end(), std::int64_t{0});
  const detail::RadiusIndex index(cloud.P, std::move(rows));

  // Per point: the k + 1 nearest (the point itself, or a duplicate of it, at distance 0 first);
  // the sum of the k distances after the first, nearest first. Only the sorted distances are
  // used, and they do not depend on which of several equidistant points the tree returned.
  r.mean_distance_mm.assign(static_cast<std::size_t>(n), 0.0);
  const std::size_t k1 = static_cast<std::size_t>(o.k) + 1;
  tbb::parallel_for(tbb::blocked_range<std::int64_t>(0, n, 1024), [&](const tbb::blocked_range<std::int64_t>& range) {
    std::vector<std::uint32_t> positions;
    std::vector<double> distances_sq;
    for (std::int64_t i = range.begin(); i != range.end(); ++i) {
      index.nearest_k(cloud.P.row(static_cast<Eigen::Index>(i)).transpose(), k1, positions, distances_sq);
      double sum = 0;
      for (std::size_t j = 1; j < distances_sq.size(); ++j) sum += std::sqrt(distances_sq[j]);
      r.mean_distance_mm[static_cast<std::size_t>(i)] = sum / static_cast<double>(o.k);
    }
  });

  // Mean and sample SD over the cloud, two passes, in index order.
  double sum = 0;
  for (double d : r.mean_distance_mm) sum += d;
  r.statistic_mean_mm = sum / static_cast<double>(n);
  double sq = 0;
  for (double d : r.mean_distance_mm) sq += (d - r.statistic_mean_mm) * (d - r.statistic_mean_mm);
  r.statistic_sd_mm = std::sqrt(sq / static_cast<double>(n - 1));
  r.threshold_mm = r.statistic_mean_mm + o.alpha * r.statistic_sd_mm;

  for (std::int64_t i = 0; i < n; ++i)
    if (!(r.mean_distance_mm[static_cast<std::size_t>(i)] > r.threshold_mm)) r.kept.push_back(i);
  r.n_kept = static_cast<std::int64_t>(r.kept.size());
  r.n_removed = n - r.n_kept;

  r.cloud = select_points(cloud, r.kept);
  r.time_s = std::chrono::duration<double>(Clock::now() - start).count();
  return r;
}

}  // namespace osteon::recon
