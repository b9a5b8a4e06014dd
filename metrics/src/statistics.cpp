#include "osteon/metrics/statistics.h"

#include "detail/neumaier_sum.h"

#include "osteon/core/error.h"
#include "osteon/core/memory.h"
#include "radix_sort.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/parallel_sort.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <numeric>
#include <string>

namespace osteon::metrics {
namespace {

// Index-order compensated sums: error independent of n, result independent of thread count.
using CompensatedSum = detail::NeumaierSum;

// The passes below run over every point of a scan (millions): they go in parallel over fixed
// blocks of kSumBlock indices, each block summed in index order, the block sums then added in
// block order. The blocks do not depend on the thread count, so neither does any result.
constexpr Eigen::Index kSumBlock = 65536;

// Compensated sums of `count` terms at once: term(i, add) calls add(k, x) for each sum k that
// index i contributes x to.
template <int count, typename Term>
std::array<double, count> block_sums(Eigen::Index n, const Term& term) {
  const Eigen::Index n_blocks = (n + kSumBlock - 1) / kSumBlock;
  std::vector<std::array<CompensatedSum, count>> partial(static_cast<std::size_t>(n_blocks));
  tbb::parallel_for(Eigen::Index{0}, n_blocks, [&](Eigen::Index b) {
    // A local accumulator, stored once: the compiler keeps it in registers.
    std::array<CompensatedSum, count> sums{};
    const auto add = [&sums](int k, double x) { sums[static_cast<std::size_t>(k)].add(x); };
    for (Eigen::Index i = b * kSumBlock; i < std::min(n, (b + 1) * kSumBlock); ++i) term(i, add);
    partial[static_cast<std::size_t>(b)] = sums;
  });
  std::array<CompensatedSum, count> total{};
  for (const auto& sums : partial) {
    for (std::size_t k = 0; k < static_cast<std::size_t>(count); ++k) total[k].add(sums[k].value());
  }
  std::array<double, count> out{};
  for (std::size_t k = 0; k < static_cast<std::size_t>(count); ++k) out[k] = total[k].value();
  return out;
}

// The lowest index in [0, n) for which bad(i) holds, or n (deterministic, checked in parallel).
template <typename Bad>
Eigen::Index first_bad_index(Eigen::Index n, const Bad& bad) {
  return tbb::parallel_reduce(
      tbb::blocked_range<Eigen::Index>(0, n, kSumBlock), n,
      [&](const tbb::blocked_range<Eigen::Index>& r, Eigen::Index first) {
        for (Eigen::Index i = r.begin(); i < r.end() && i < first; ++i) {
          if (bad(i)) return i;
        }
        return first;
      },
      [](Eigen::Index a, Eigen::Index b) { return std::min(a, b); });
}

void check_sample(const Eigen::Ref<const Eigen::VectorXd>& values, const Eigen::VectorXd* weights,
                  const char* what) {
  const Eigen::Index bad_value = first_bad_index(values.size(), [&](Eigen::Index i) { return !std::isfinite(values[i]); });
  if (bad_value < values.size()) {
    throw InvalidInput(std::string(what) + ": value " + std::to_string(bad_value) + " is not finite");
  }
  if (!weights) return;
  if (weights->size() != values.size()) {
    throw InvalidInput(std::string(what) + ": " + std::to_string(weights->size()) + " weights for " +
                       std::to_string(values.size()) + " values");
  }
  const Eigen::Index bad_weight = first_bad_index(
      weights->size(), [&](Eigen::Index i) { return !std::isfinite((*weights)[i]) || (*weights)[i] < 0; });
  if (bad_weight < weights->size()) {
    throw InvalidInput(std::string(what) + ": weight " + std::to_string(bad_weight) + " must be finite and >= 0, got " +
                       std::to_string((*weights)[bad_weight]));
  }
}

// Order-preserving bit keys of finite doubles other than -0: unsigned order of the keys is
// the numeric order of the values, and the map is invertible.
inline std::uint64_t order_key(double x) {
  std::uint64_t b;
  std::memcpy(&b, &x, sizeof b);
  return (b >> 63) ? ~b : b | (std::uint64_t{1} << 63);
}
inline double from_order_key(std::uint64_t k) {
  const std::uint64_t b = (k >> 63) ? k & ~(std::uint64_t{1} << 63) : ~k;
  double x;
  std::memcpy(&x, &b, sizeof x);
  return x;
}

// Values with positive weight, sorted, with Hazen plotting positions.
//
// Unit weights (none given, or every weight 0 or 1, as for the included points of a scan) take
// a fast path with the same result to the bit: the positive-weight values are sorted as plain
// doubles (ties are equal bits, so their order is invisible) and the positions are computed on
// demand as (k + 1 - 0.5) / n, which is what the general formula gives, since compensated sums
// of ones are exact integers. Values equal to -0 take the general path: a pair sort orders -0
// and +0 by index, bit keys would not.
struct SortedSample {
  std::vector<double> x, position;  // position: empty when unit
  double total_weight = 0;
  bool unit = false;

  SortedSample(const Eigen::Ref<const Eigen::VectorXd>& values, const Eigen::VectorXd* weights) {
    const Eigen::Index n = values.size();
    unit = first_bad_index(n, [&](Eigen::Index i) {
             return (weights && (*weights)[i] != 0 && (*weights)[i] != 1) || (values[i] == 0 && std::signbit(values[i]));
           }) == n;
    if (unit) {
      std::vector<std::uint64_t> keys;
      resize_prepared(keys, static_cast<std::size_t>(weights ? (weights->array() > 0).count() : n));
      if (weights) {
        std::size_t kept = 0;
        for (Eigen::Index i = 0; i < n; ++i) {
          if ((*weights)[i] > 0) keys[kept++] = order_key(values[i]);
        }
      } else {
        tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n, kSumBlock), [&](const tbb::blocked_range<Eigen::Index>& r) {
          for (Eigen::Index i = r.begin(); i < r.end(); ++i) keys[static_cast<std::size_t>(i)] = order_key(values[i]);
        });
      }
      detail::radix_sort(keys);
      const std::size_t m = keys.size();
      resize_prepared(x, m);
      tbb::parallel_for(tbb::blocked_range<std::size_t>(0, m, 65536), [&](const tbb::blocked_range<std::size_t>& r) {
        for (std::size_t k = r.begin(); k < r.end(); ++k) x[k] = from_order_key(keys[k]);
      });
      total_weight = static_cast<double>(x.size());
      return;
    }
    // Sorting (value, index) pairs is the stable sort by value (ties keep index order, which
    // fixes the plotting positions of tied weighted values), and unlike an indirect
    // std::stable_sort it runs in parallel.
    std::vector<std::pair<double, Eigen::Index>> sorted;
    sorted.reserve(static_cast<std::size_t>(n));
    prepare_for_writing(sorted.data(), static_cast<std::size_t>(n) * sizeof(sorted[0]));
    for (Eigen::Index i = 0; i < n; ++i) {
      if (!weights || (*weights)[i] > 0) sorted.emplace_back(values[i], i);
    }
    tbb::parallel_sort(sorted.begin(), sorted.end());
    CompensatedSum total;
    for (const auto& [value, i] : sorted) total.add(weights ? (*weights)[i] : 1.0);
    total_weight = total.value();
    resize_prepared(x, sorted.size());
    resize_prepared(position, sorted.size());
    CompensatedSum cumulative;
    for (std::size_t k = 0; k < sorted.size(); ++k) {
      const double w = weights ? (*weights)[sorted[k].second] : 1.0;
      cumulative.add(w);
      x[k] = sorted[k].first;
      position[k] = (cumulative.value() - 0.5 * w) / total_weight;
    }
  }

  double position_of(std::size_t k) const {
    return unit ? (static_cast<double>(k + 1) - 0.5) / total_weight : position[k];
  }

  double quantile(double p) const {
    if (x.empty()) return 0;
    if (p <= position_of(0)) return x.front();
    if (p >= position_of(x.size() - 1)) return x.back();
    // k: the first position above p, so position[k-1] <= p < position[k] (upper_bound).
    std::size_t lo = 0, hi = x.size();
    while (lo < hi) {
      const std::size_t mid = lo + (hi - lo) / 2;
      if (p < position_of(mid)) {
        hi = mid;
      } else {
        lo = mid + 1;
      }
    }
    const std::size_t k = lo;
    const double span = position_of(k) - position_of(k - 1);
    const double t = span > 0 ? (p - position_of(k - 1)) / span : 0.0;
    return x[k - 1] + t * (x[k] - x[k - 1]);
  }
};

}  // namespace

double quantile(const Eigen::Ref<const Eigen::VectorXd>& values, double p, const Eigen::VectorXd* weights) {
  if (!(p >= 0 && p <= 1)) throw InvalidInput("metrics::quantile: p must be in [0, 1], got " + std::to_string(p));
  check_sample(values, weights, "metrics::quantile");
  return SortedSample(values, weights).quantile(p);
}

std::vector<double> quantiles(const Eigen::Ref<const Eigen::VectorXd>& values, const std::vector<double>& ps,
                              const Eigen::VectorXd* weights) {
  for (const double p : ps)
    if (!(p >= 0 && p <= 1)) throw InvalidInput("metrics::quantiles: p must be in [0, 1], got " + std::to_string(p));
  check_sample(values, weights, "metrics::quantiles");
  const SortedSample sorted(values, weights);
  std::vector<double> out;
  out.reserve(ps.size());
  for (const double p : ps) out.push_back(sorted.quantile(p));
  return out;
}

namespace {

ValueSummary summarize_sorted(const Eigen::Ref<const Eigen::VectorXd>& values, const Eigen::VectorXd* weights,
                              const SortedSample& sorted) {
  ValueSummary s;
  s.count = static_cast<std::int64_t>(sorted.x.size());
  if (s.count == 0 || !(sorted.total_weight > 0)) return ValueSummary{};
  s.total_weight = sorted.total_weight;
  const auto [sum, sum_sq] = block_sums<2>(values.size(), [&](Eigen::Index i, const auto& add) {
    const double w = weights ? (*weights)[i] : 1.0;
    if (w <= 0) return;
    add(0, w * values[i]);
    add(1, w * values[i] * values[i]);
  });
  s.mean = sum / s.total_weight;
  s.rms = std::sqrt(std::max(0.0, sum_sq / s.total_weight));
  // Second pass around the mean: the one-pass formula E[x²] − mean² cancels badly.
  const double mean = s.mean;
  const double deviation_sq = block_sums<1>(values.size(), [&](Eigen::Index i, const auto& add) {
    const double w = weights ? (*weights)[i] : 1.0;
    if (w <= 0) return;
    add(0, w * (values[i] - mean) * (values[i] - mean));
  })[0];
  s.sd = std::sqrt(std::max(0.0, deviation_sq / s.total_weight));
  s.min = sorted.x.front();
  s.max = sorted.x.back();
  s.p05 = sorted.quantile(0.05);
  s.p25 = sorted.quantile(0.25);
  s.median = sorted.quantile(0.5);
  s.p75 = sorted.quantile(0.75);
  s.p90 = sorted.quantile(0.90);
  s.p95 = sorted.quantile(0.95);
  s.p99 = sorted.quantile(0.99);
  return s;
}

}  // namespace

ValueSummary summarize(const Eigen::Ref<const Eigen::VectorXd>& values, const Eigen::VectorXd* weights) {
  check_sample(values, weights, "metrics::summarize");
  return summarize_sorted(values, weights, SortedSample(values, weights));
}

DistanceStatistics distance_statistics(const Eigen::Ref<const Eigen::VectorXd>& distances_mm,
                                       const Eigen::VectorXd* signed_mm, const Eigen::VectorXd* weights,
                                       const DistanceStatisticsOptions& options) {
  const char* what = "metrics::distance_statistics";
  check_sample(distances_mm, weights, what);
  const Eigen::Index negative = first_bad_index(distances_mm.size(), [&](Eigen::Index i) { return distances_mm[i] < 0; });
  if (negative < distances_mm.size()) {
    throw InvalidInput(std::string(what) + ": distance " + std::to_string(negative) + " is negative (" +
                       std::to_string(distances_mm[negative]) + " mm); pass signed values separately");
  }
  if (signed_mm && signed_mm->size() != distances_mm.size()) {
    throw InvalidInput(std::string(what) + ": " + std::to_string(signed_mm->size()) + " signed values for " +
                       std::to_string(distances_mm.size()) + " distances");
  }
  if (options.max_distance_mm && !(*options.max_distance_mm >= 0)) {
    throw InvalidInput("DistanceStatisticsOptions::max_distance_mm must be >= 0, got " +
                       std::to_string(*options.max_distance_mm));
  }
  if (options.histogram_bins < 1 || options.histogram_bins > 100000) {
    throw InvalidInput("DistanceStatisticsOptions::histogram_bins must be in [1, 100000], got " +
                       std::to_string(options.histogram_bins));
  }
  if (options.histogram_max_mm && !(*options.histogram_max_mm > 0)) {
    throw InvalidInput("DistanceStatisticsOptions::histogram_max_mm must be > 0, got " +
                       std::to_string(*options.histogram_max_mm));
  }
  for (double t : options.tolerances_mm) {
    if (!(t > 0) || !std::isfinite(t)) {
      throw InvalidInput("DistanceStatisticsOptions::tolerances_mm must all be > 0, got " + std::to_string(t));
    }
  }

  const Eigen::Index n = distances_mm.size();
  // Included weights: the caller's weights with outliers (beyond the cut-off) zeroed; without
  // weights and with nothing cut off, none (all ones: the same sums, without 8 bytes a value
  // of fresh memory).
  DistanceStatistics stats;
  stats.max_distance_mm = options.max_distance_mm;
  // Sum 2 counts the excluded points: sums of ones are exact integers.
  const auto [all_weight, excluded_weight, n_excluded] = block_sums<3>(n, [&](Eigen::Index i, const auto& add) {
    const double w = weights ? (*weights)[i] : 1.0;
    add(0, w);
    if (options.max_distance_mm && distances_mm[i] > *options.max_distance_mm) {
      add(1, w);
      add(2, 1.0);
    }
  });
  stats.n_excluded = static_cast<std::int64_t>(n_excluded);
  Eigen::VectorXd included_storage;
  const Eigen::VectorXd* included = weights;
  if (weights || stats.n_excluded > 0) {
    included_storage.resize(n);
    prepare_for_writing(included_storage.data(), static_cast<std::size_t>(n) * sizeof(double));
    for (Eigen::Index i = 0; i < n; ++i) {
      const bool cut = options.max_distance_mm && distances_mm[i] > *options.max_distance_mm;
      included_storage[i] = cut ? 0.0 : (weights ? (*weights)[i] : 1.0);
    }
    included = &included_storage;
  }
  auto weight = [&](Eigen::Index i) { return included ? (*included)[i] : 1.0; };
  stats.excluded_weight_fraction = all_weight > 0 ? excluded_weight / all_weight : 0.0;
  const SortedSample sorted(distances_mm, included);
  stats.summary = summarize_sorted(distances_mm, included, sorted);
  const double W = stats.summary.total_weight;

  if (signed_mm) {
    const auto [n_signed, signed_weight, signed_sum] = block_sums<3>(n, [&](Eigen::Index i, const auto& add) {
      if (weight(i) <= 0 || std::isnan((*signed_mm)[i])) return;
      add(0, 1.0);
      add(1, weight(i));
      add(2, weight(i) * (*signed_mm)[i]);
    });
    stats.n_signed = static_cast<std::int64_t>(n_signed);
    if (stats.n_signed > 0 && signed_weight > 0) {
      const double mean = signed_sum / signed_weight;
      const double deviation_sq = block_sums<1>(n, [&](Eigen::Index i, const auto& add) {
        if (weight(i) <= 0 || std::isnan((*signed_mm)[i])) return;
        const double d = (*signed_mm)[i] - mean;
        add(0, weight(i) * d * d);
      })[0];
      stats.mean_signed_mm = mean;
      stats.sd_signed_mm = std::sqrt(deviation_sq / signed_weight);
    }
  }

  // With unit weights, counts come from the sorted values: compensated sums of ones are exact
  // integers, so the shares are the same to the bit.
  stats.tolerances_mm = options.tolerances_mm;
  for (double t : options.tolerances_mm) {
    if (sorted.unit) {
      const auto within = std::upper_bound(sorted.x.begin(), sorted.x.end(), t) - sorted.x.begin();
      stats.share_within.push_back(W > 0 ? static_cast<double>(within) / W : 0.0);
      continue;
    }
    CompensatedSum within;
    for (Eigen::Index i = 0; i < n; ++i) {
      if (weight(i) > 0 && distances_mm[i] <= t) within.add(weight(i));
    }
    stats.share_within.push_back(W > 0 ? within.value() / W : 0.0);
  }

  const int bins = options.histogram_bins;
  const double top = options.histogram_max_mm.value_or(stats.summary.count > 0 && stats.summary.max > 0
                                                           ? stats.summary.max
                                                           : 1.0);
  Histogram& h = stats.histogram;
  h.edges_mm.resize(static_cast<std::size_t>(bins) + 1);
  for (int b = 0; b <= bins; ++b) h.edges_mm[static_cast<std::size_t>(b)] = top * b / bins;
  h.counts.assign(static_cast<std::size_t>(bins), 0);
  auto bin_of = [&](double d) {
    const auto b = static_cast<std::size_t>(std::floor(d / top * bins));
    return std::min(b, static_cast<std::size_t>(bins) - 1);  // the last bin is closed on the right
  };
  h.weight_fractions.resize(static_cast<std::size_t>(bins));
  if (sorted.unit) {
    // bin_of is monotone in d (each rounding step is), so each bin is a run of the sorted values.
    const auto end = std::upper_bound(sorted.x.begin(), sorted.x.end(), top);
    auto from = sorted.x.begin();
    for (std::size_t b = 0; b < static_cast<std::size_t>(bins); ++b) {
      const auto to = std::partition_point(from, end, [&](double d) { return bin_of(d) <= b; });
      h.counts[b] = to - from;
      h.weight_fractions[b] = W > 0 ? static_cast<double>(h.counts[b]) / W : 0.0;
      from = to;
    }
    return stats;
  }
  std::vector<CompensatedSum> bin_weight(static_cast<std::size_t>(bins));
  for (Eigen::Index i = 0; i < n; ++i) {
    if (weight(i) <= 0 || distances_mm[i] > top) continue;
    const std::size_t b = bin_of(distances_mm[i]);
    ++h.counts[b];
    bin_weight[b].add(weight(i));
  }
  for (std::size_t b = 0; b < bin_weight.size(); ++b) h.weight_fractions[b] = W > 0 ? bin_weight[b].value() / W : 0.0;
  return stats;
}

}  // namespace osteon::metrics
