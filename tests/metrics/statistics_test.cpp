#include "osteon/metrics/statistics.h"

#include "osteon/core/error.h"
#include "osteon/core/rng.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <optional>
#include <utility>
#include <vector>

namespace osteon::metrics {
namespace {

Eigen::VectorXd vec(std::initializer_list<double> v) {
  Eigen::VectorXd out(static_cast<Eigen::Index>(v.size()));
  Eigen::Index i = 0;
  for (double x : v) out[i++] = x;
  return out;
}

TEST(Quantile, HazenDefinitionOnSmallSamples) {
  // Positions (k - 0.5)/n for n = 4: 0.125, 0.375, 0.625, 0.875 (numpy method="hazen").
  const Eigen::VectorXd x = vec({4, 1, 3, 2});
  EXPECT_DOUBLE_EQ(quantile(x, 0.5), 2.5);
  EXPECT_DOUBLE_EQ(quantile(x, 0.125), 1.0);
  EXPECT_DOUBLE_EQ(quantile(x, 0.25), 1.5);
  EXPECT_DOUBLE_EQ(quantile(x, 0.0), 1.0);   // clamped
  EXPECT_DOUBLE_EQ(quantile(x, 1.0), 4.0);
  EXPECT_DOUBLE_EQ(quantile(x, 0.95), 4.0);  // beyond the last position
  EXPECT_DOUBLE_EQ(quantile(vec({1, 2, 3}), 0.5), 2.0);
}

TEST(Quantile, EqualWeightsAreUnweightedAndScaleDoesNotMatter) {
  // Area weights may be in mm^2 or m^2: only their ratios may matter.
  const Eigen::VectorXd x = vec({1, 2, 5, 7});
  const Eigen::VectorXd equal = vec({2.5, 2.5, 2.5, 2.5});
  const Eigen::VectorXd w = vec({1, 3, 1, 2});
  const Eigen::VectorXd w_scaled = w * 1e-6;
  for (double p : {0.05, 0.2, 0.35, 0.5, 0.7, 0.9, 0.99}) {
    EXPECT_NEAR(quantile(x, p, &equal), quantile(x, p), 1e-15) << p;
    EXPECT_NEAR(quantile(x, p, &w_scaled), quantile(x, p, &w), 1e-12) << p;
  }
  // Positions (S_k - w_k/2)/W with W = 7: 0.5/7, 2.5/7, 4.5/7, 6/7; the median (3.5/7) lies
  // halfway between the positions of 2 and 5.
  EXPECT_NEAR(quantile(x, 0.5, &w), 3.5, 1e-15);
}

TEST(Quantile, RejectsBadInput) {
  EXPECT_THROW(quantile(vec({1, 2}), 1.5), InvalidInput);
  EXPECT_THROW(quantile(vec({1, std::numeric_limits<double>::quiet_NaN()}), 0.5), InvalidInput);
  const Eigen::VectorXd negative = vec({1, -1});
  EXPECT_THROW(quantile(vec({1, 2}), 0.5, &negative), InvalidInput);
}

TEST(Summarize, MomentsOfAKnownSample) {
  const ValueSummary s = summarize(vec({1, 2, 3, 4, 5}));
  EXPECT_EQ(s.count, 5);
  EXPECT_DOUBLE_EQ(s.mean, 3.0);
  EXPECT_DOUBLE_EQ(s.sd, std::sqrt(2.0));         // population form
  EXPECT_DOUBLE_EQ(s.rms, std::sqrt(11.0));
  EXPECT_DOUBLE_EQ(s.median, 3.0);
  EXPECT_DOUBLE_EQ(s.min, 1.0);
  EXPECT_DOUBLE_EQ(s.max, 5.0);
}

TEST(Summarize, LargeOffsetDoesNotCancel) {
  // sd of {1e9 + 1, 1e9 + 2, 1e9 + 3} is sqrt(2/3): the one-pass formula loses it entirely.
  const ValueSummary s = summarize(vec({1e9 + 1, 1e9 + 2, 1e9 + 3}));
  EXPECT_NEAR(s.sd, std::sqrt(2.0 / 3.0), 1e-6);
}

TEST(Summarize, UniformSampleQuantilesConverge) {
  Rng rng(5);
  Eigen::VectorXd x(100000);
  for (Eigen::Index i = 0; i < x.size(); ++i) x[i] = rng.uniform01();
  const ValueSummary s = summarize(x);
  EXPECT_NEAR(s.median, 0.5, 0.005);
  EXPECT_NEAR(s.p95, 0.95, 0.003);
  EXPECT_NEAR(s.p99, 0.99, 0.001);
  EXPECT_NEAR(s.sd, std::sqrt(1.0 / 12.0), 0.002);
}

TEST(Summarize, EmptyAndZeroWeight) {
  EXPECT_EQ(summarize(Eigen::VectorXd()).count, 0);
  const Eigen::VectorXd zero = vec({0, 0});
  EXPECT_EQ(summarize(vec({1, 2}), &zero).count, 0);
}

TEST(DistanceStatistics, CutoffIsReportedNotSilent) {
  const Eigen::VectorXd d = vec({0.01, 0.02, 0.03, 5.0});
  DistanceStatisticsOptions options;
  options.max_distance_mm = 1.0;
  const DistanceStatistics s = distance_statistics(d, nullptr, nullptr, options);
  EXPECT_EQ(s.n_excluded, 1);
  EXPECT_DOUBLE_EQ(s.excluded_weight_fraction, 0.25);
  EXPECT_EQ(s.summary.count, 3);
  EXPECT_DOUBLE_EQ(s.summary.max, 0.03);
  EXPECT_NEAR(s.summary.mean, 0.02, 1e-15);
}

TEST(DistanceStatistics, ShareWithinAndBiasWithUndefinedSigns) {
  const Eigen::VectorXd d = vec({0.005, 0.02, 0.2, 2.0});
  const Eigen::VectorXd s = vec({-0.005, 0.02, std::numeric_limits<double>::quiet_NaN(), 2.0});
  DistanceStatisticsOptions options;
  options.tolerances_mm = {0.01, 0.1, 1.0};
  const DistanceStatistics stats = distance_statistics(d, &s, nullptr, options);
  ASSERT_EQ(stats.share_within.size(), 3u);
  EXPECT_DOUBLE_EQ(stats.share_within[0], 0.25);
  EXPECT_DOUBLE_EQ(stats.share_within[1], 0.5);
  EXPECT_DOUBLE_EQ(stats.share_within[2], 0.75);
  EXPECT_EQ(stats.n_signed, 3);
  ASSERT_TRUE(stats.mean_signed_mm);
  EXPECT_NEAR(*stats.mean_signed_mm, (-0.005 + 0.02 + 2.0) / 3, 1e-15);
}

TEST(DistanceStatistics, WeightedHistogramSumsToOne) {
  Rng rng(9);
  Eigen::VectorXd d(1000), w(1000);
  for (Eigen::Index i = 0; i < d.size(); ++i) {
    d[i] = rng.uniform(0, 2);
    w[i] = rng.uniform(0.1, 3);
  }
  DistanceStatisticsOptions options;
  options.histogram_bins = 8;
  const DistanceStatistics s = distance_statistics(d, nullptr, &w, options);
  std::int64_t count = 0;
  double fraction = 0;
  for (std::size_t b = 0; b < s.histogram.counts.size(); ++b) {
    count += s.histogram.counts[b];
    fraction += s.histogram.weight_fractions[b];
  }
  EXPECT_EQ(count, 1000);
  EXPECT_NEAR(fraction, 1.0, 1e-12);
  EXPECT_DOUBLE_EQ(s.histogram.edges_mm.back(), s.summary.max);  // the max lands in the last bin
  EXPECT_DOUBLE_EQ(s.summary.mean, (w.array() * d.array()).sum() / w.sum());
}

void expect_same(const DistanceStatistics& a, const DistanceStatistics& b) {
  const ValueSummary &x = a.summary, &y = b.summary;
  EXPECT_EQ(x.count, y.count);
  for (auto [u, v] : {std::pair{x.min, y.min}, {x.max, y.max}, {x.mean, y.mean}, {x.sd, y.sd}, {x.rms, y.rms},
                      {x.p05, y.p05}, {x.p25, y.p25}, {x.median, y.median}, {x.p75, y.p75}, {x.p90, y.p90},
                      {x.p95, y.p95}, {x.p99, y.p99}}) {
    EXPECT_EQ(u, v);
  }
  EXPECT_EQ(a.mean_signed_mm, b.mean_signed_mm);
  EXPECT_EQ(a.sd_signed_mm, b.sd_signed_mm);
  EXPECT_EQ(a.n_signed, b.n_signed);
  EXPECT_EQ(a.n_excluded, b.n_excluded);
  EXPECT_EQ(a.excluded_weight_fraction, b.excluded_weight_fraction);
  EXPECT_EQ(a.share_within, b.share_within);
  EXPECT_EQ(a.histogram.edges_mm, b.histogram.edges_mm);
  EXPECT_EQ(a.histogram.counts, b.histogram.counts);
  EXPECT_EQ(a.histogram.weight_fractions, b.histogram.weight_fractions);
}

TEST(DistanceStatistics, UnitWeightFastPathEqualsWeightedPath) {
  // No weights, or weights of 0 and 1, take the radix-sort path; weights of 0 and 2 the general
  // one. Doubling every weight changes no statistic in exact arithmetic, and here not in any
  // bit either (positions (2k + 1)/(2n), sums scaled by 2). Values on a coarse grid tie often;
  // zeros, far outliers and a cut-off included.
  const Eigen::Index n = 200000;
  Eigen::VectorXd d(n), s(n), ones(n), twos(n), mask1(n), mask2(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    Rng rng = rng_for(17, static_cast<std::uint64_t>(i));
    d[i] = std::round(std::abs(rng.normal()) * 0.03 * 1e4) * 1e-4;
    if (i % 211 == 0) d[i] = rng.uniform(1, 10);
    if (i % 97 == 0) d[i] = 0;
    s[i] = (i % 389 == 0) ? std::numeric_limits<double>::quiet_NaN() : (rng.uniform(0, 1) < 0.5 ? -d[i] : d[i]);
    ones[i] = 1;
    twos[i] = 2;
    const bool keep = i % 7 != 3;
    mask1[i] = keep ? 1 : 0;
    mask2[i] = keep ? 2 : 0;
  }
  for (const bool cut : {false, true}) {
    DistanceStatisticsOptions options;
    if (cut) options.max_distance_mm = 0.5;
    options.histogram_bins = 57;
    const DistanceStatistics general = distance_statistics(d, &s, &twos, options);
    expect_same(distance_statistics(d, &s, nullptr, options), general);
    expect_same(distance_statistics(d, &s, &ones, options), general);
    expect_same(distance_statistics(d, &s, &mask1, options), distance_statistics(d, &s, &mask2, options));
  }
  for (double p : {0.0, 1e-7, 0.01, 0.37, 0.5, 0.9, 0.99, 0.999999, 1.0}) {
    EXPECT_EQ(quantile(d, p), quantile(d, p, &twos)) << p;
    EXPECT_EQ(quantile(d, p, &mask1), quantile(d, p, &mask2)) << p;
  }
  // Against a direct reading of the definition (sorted copy, positions (k + 0.5)/n).
  std::vector<double> sorted(d.data(), d.data() + n);
  std::sort(sorted.begin(), sorted.end());
  const ValueSummary summary = summarize(d);
  EXPECT_EQ(summary.min, sorted.front());
  EXPECT_EQ(summary.max, sorted.back());
  const double h = 0.9 * static_cast<double>(n) - 0.5;  // position 0.9 = (k + 0.5)/n
  const auto k = static_cast<std::size_t>(std::floor(h));
  EXPECT_NEAR(summary.p90, sorted[k] + (h - static_cast<double>(k)) * (sorted[k + 1] - sorted[k]), 1e-15);
}

TEST(DistanceStatistics, ParallelSumsDoNotDependOnThreadCountAndStayExact) {
  // Sums run over fixed blocks of 65536 values: 5 blocks plus a partial one here. The result
  // must be the same bits on 1, 2 and 3 threads, and as accurate as one compensated sum.
  const Eigen::Index n = 5 * 65536 + 123;
  Eigen::VectorXd d(n), s(n), w(n);
  long double sum = 0, sum_signed = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    Rng rng = rng_for(23, static_cast<std::uint64_t>(i));
    d[i] = 1000 + std::abs(rng.normal());  // a large offset: a plain sum would lose digits
    s[i] = rng.uniform(0, 1) < 0.3 ? -d[i] : d[i];
    w[i] = rng.uniform(0.5, 2);
    sum += d[i];
    sum_signed += s[i];
  }
  DistanceStatisticsOptions options;
  options.max_distance_mm = 1002.5;
  std::vector<DistanceStatistics> plain, weighted;
  for (const int threads : {1, 2, 3}) {
    tbb::global_control control(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));
    plain.push_back(distance_statistics(d, &s, nullptr, DistanceStatisticsOptions{}));
    weighted.push_back(distance_statistics(d, &s, &w, options));
  }
  for (std::size_t k = 1; k < plain.size(); ++k) {
    expect_same(plain[k], plain[0]);
    expect_same(weighted[k], weighted[0]);
  }
  EXPECT_NEAR(plain[0].summary.mean, static_cast<double>(sum / n), 1e-12);
  EXPECT_NEAR(*plain[0].mean_signed_mm, static_cast<double>(sum_signed / n), 1e-12);
  EXPECT_EQ(plain[0].n_signed, n);
  Eigen::Index beyond = 0;
  for (Eigen::Index i = 0; i < n; ++i) beyond += d[i] > 1002.5;
  EXPECT_GT(beyond, 0);
  EXPECT_EQ(weighted[0].n_excluded, beyond);

  // The first bad value is named, whichever block a thread reaches first.
  d[250000] = std::numeric_limits<double>::quiet_NaN();
  d[70000] = std::numeric_limits<double>::infinity();
  try {
    distance_statistics(d, &s, nullptr, DistanceStatisticsOptions{});
    FAIL() << "no error";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("value 70000 "), std::string::npos) << e.what();
  }
  d[70000] = -1;
  d[250000] = 0;
  d[300000] = -2;
  try {
    distance_statistics(d, &s, nullptr, DistanceStatisticsOptions{});
    FAIL() << "no error";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("distance 70000 "), std::string::npos) << e.what();
  }
}

TEST(Summarize, NegativeZeroAndUnitWeights) {
  // -0 and +0 compare equal; the result must not depend on which path sorts them.
  const Eigen::VectorXd x = vec({0.0, -0.0, 1.0, -0.0, 2.0});
  const Eigen::VectorXd twos = Eigen::VectorXd::Constant(5, 2.0);
  const ValueSummary a = summarize(x), b = summarize(x, &twos);
  EXPECT_EQ(std::signbit(a.min), std::signbit(b.min));
  EXPECT_EQ(a.median, b.median);
  EXPECT_EQ(a.p25, b.p25);
}

// ---- Radix select against the full-sort definition --------------------------------------------
//
// Unit weights (none, or 0/1) take the radix-select path; these tests hold it to a direct reading
// of the definition on a sorted copy, to the bit, so that a wrong bucket, rank or bound fails.

// The Hazen quantile of an ascending sample with positions (k + 0.5)/m, in the same arithmetic.
double reference_quantile(const std::vector<double>& sorted, double p) {
  const std::size_t m = sorted.size();
  if (m == 0) return 0;
  const auto position = [m](std::size_t k) { return (static_cast<double>(k + 1) - 0.5) / static_cast<double>(m); };
  if (p <= position(0)) return sorted.front();
  if (p >= position(m - 1)) return sorted.back();
  std::size_t k = 1;
  while (!(p < position(k))) ++k;  // linear: independent of the binary search under test
  const double t = (p - position(k - 1)) / (position(k) - position(k - 1));
  return sorted[k - 1] + t * (sorted[k] - sorted[k - 1]);
}

std::vector<double> included_sorted(const Eigen::VectorXd& x, const Eigen::VectorXd* mask) {
  std::vector<double> out;
  for (Eigen::Index i = 0; i < x.size(); ++i) {
    if (!mask || (*mask)[i] > 0) out.push_back(x[i]);
  }
  std::sort(out.begin(), out.end());
  return out;
}

// Probabilities at, just below and just above every end and a few interior positions, plus
// 0, 1 and the summary's.
std::vector<double> edge_probabilities(std::size_t m) {
  std::vector<double> ps = {0.0, 1.0, 0.05, 0.25, 0.5, 0.75, 0.9, 0.95, 0.99, 1e-300, 1 - 1e-16};
  if (m == 0) return ps;
  const double n = static_cast<double>(m);
  for (const std::size_t k : {std::size_t{0}, std::size_t{1}, m / 3, m / 2, m - 2, m - 1}) {
    if (k >= m) continue;
    const double position = (static_cast<double>(k + 1) - 0.5) / n;
    for (const double p : {position, std::nextafter(position, 0.0), std::nextafter(position, 1.0)}) {
      if (p >= 0 && p <= 1) ps.push_back(p);
    }
  }
  return ps;
}

template <typename Body>
void on_threads(const Body& body) {
  // global_control lets an arena have more threads than this machine has cores.
  tbb::global_control control(tbb::global_control::max_allowed_parallelism, 3);
  for (const int threads : {1, 2, 3}) {
    tbb::task_arena arena(threads);
    arena.execute([&] { body(threads); });
  }
}

// Samples that stress the buckets: ties on a coarse grid, many zeros, negative values, a key
// range spanning all magnitudes, a range of a few ulps (deep levels), one narrow cluster with
// far outliers (one huge bucket), all equal.
std::vector<Eigen::VectorXd> select_samples() {
  std::vector<Eigen::VectorXd> out;
  const auto make = [&](Eigen::Index n, std::uint64_t seed, const std::function<double(Rng&, Eigen::Index)>& f) {
    Eigen::VectorXd x(n);
    for (Eigen::Index i = 0; i < n; ++i) {
      Rng rng = rng_for(seed, static_cast<std::uint64_t>(i));
      x[i] = f(rng, i);
    }
    out.push_back(x);
  };
  for (const Eigen::Index n : {0, 1, 2, 3, 7, 1024, 1025, 4099, 300001}) {
    make(n, 31, [](Rng& r, Eigen::Index) { return std::round(r.normal() * 20) / 8; });  // ties, +0
    make(n, 32, [](Rng& r, Eigen::Index i) { return i % 3 == 0 ? 0.0 : std::abs(r.normal()) * 0.03; });
  }
  make(200000, 33, [](Rng& r, Eigen::Index) {
    const double u = r.uniform(-300, 300);
    return (r.uniform01() < 0.5 ? -1 : 1) * std::pow(10.0, u);  // 1e-300 .. 1e300, both signs
  });
  make(200000, 34, [](Rng& r, Eigen::Index) {
    return std::nextafter(1.0, 2.0) + static_cast<double>(r.next_u64() % 64) * 0x1p-52;  // 64 adjacent doubles
  });
  make(200000, 35, [](Rng& r, Eigen::Index i) {
    if (i == 17) return 0.0;
    if (i == 99) return 1e300;
    return 1.0 + r.uniform01() * 1e-9;  // one narrow cluster between two far outliers
  });
  make(100000, 36, [](Rng&, Eigen::Index) { return 0.125; });
  make(70000, 37, [](Rng& r, Eigen::Index) { return std::numeric_limits<double>::denorm_min() * (r.next_u64() % 5); });
  return out;
}

TEST(Quantile, RadixSelectEqualsFullSortOnHardSamples) {
  for (const Eigen::VectorXd& x : select_samples()) {
    const Eigen::Index n = x.size();
    Eigen::VectorXd mask(n);
    for (Eigen::Index i = 0; i < n; ++i) mask[i] = (i * 7919) % 5 == 1 ? 0.0 : 1.0;
    for (const Eigen::VectorXd* m : std::array<const Eigen::VectorXd*, 2>{nullptr, &mask}) {
      const std::vector<double> sorted = included_sorted(x, m);
      const std::vector<double> ps = edge_probabilities(sorted.size());
      std::vector<double> want;
      for (const double p : ps) want.push_back(reference_quantile(sorted, p));
      on_threads([&](int threads) {
        const std::vector<double> got = quantiles(x, ps, m);
        for (std::size_t j = 0; j < ps.size(); ++j) {
          // EXPECT_EQ, not near: bits. (Equal bits compare equal; none of these are NaN.)
          EXPECT_EQ(got[j], want[j]) << "n " << n << " mask " << (m != nullptr) << " p " << ps[j] << " threads "
                                     << threads;
        }
        if (!sorted.empty()) {
          const ValueSummary s = summarize(x, m);
          EXPECT_EQ(s.min, sorted.front());
          EXPECT_EQ(s.max, sorted.back());
          EXPECT_EQ(s.median, reference_quantile(sorted, 0.5));
          EXPECT_EQ(s.p99, reference_quantile(sorted, 0.99));
          EXPECT_EQ(s.count, static_cast<std::int64_t>(sorted.size()));
        } else {
          EXPECT_EQ(summarize(x, m).count, 0);
        }
      });
    }
  }
}

TEST(Quantile, RadixSelectEqualsWeightedPathAndSignedZeroes) {
  // The general path (weights of 2: positions (2k + 1)/(2m), the same numbers) sorts pairs.
  for (const Eigen::VectorXd& x : select_samples()) {
    if (x.size() == 0) continue;
    const Eigen::VectorXd twos = Eigen::VectorXd::Constant(x.size(), 2.0);
    const std::vector<double> ps = edge_probabilities(static_cast<std::size_t>(x.size()));
    EXPECT_EQ(quantiles(x, ps), quantiles(x, ps, &twos)) << x.size();
  }
  // -0 among the values sends the sample to the general path; +0 alone stays on the select path.
  // Both give the same numbers (-0 == +0), and the select path's zeros are +0.
  Eigen::VectorXd z(3000);
  for (Eigen::Index i = 0; i < z.size(); ++i) z[i] = i % 4 == 0 ? -1.0 : (i % 4 == 1 ? 1.0 : 0.0);
  const double median_plus = quantile(z, 0.5);
  EXPECT_EQ(median_plus, 0.0);
  EXPECT_FALSE(std::signbit(median_plus));
  z[5] = -0.0;
  EXPECT_EQ(quantile(z, 0.5), 0.0);
}

TEST(DistanceStatistics, SelectSharesAndHistogramEqualDirectCounts) {
  // Shares and bin counts from the select's bounds against counting every value; bin edges and
  // tolerances hit exactly (and one ulp either side), a histogram top below the maximum, many
  // bins, a cut-off, on 1, 2 and 3 threads.
  const Eigen::Index n = 250000;
  Eigen::VectorXd d(n);
  const double top = 0.6;
  const int bins = 97;
  for (Eigen::Index i = 0; i < n; ++i) {
    Rng rng = rng_for(41, static_cast<std::uint64_t>(i));
    d[i] = std::abs(rng.normal()) * 0.05;
    if (i % 5 == 0) d[i] = std::round(d[i] * 1000) / 1000;  // ties
    if (i % 13 == 0) {
      const double edge = top * static_cast<double>(rng.next_u64() % (bins + 1)) / bins;
      const int side = static_cast<int>(rng.next_u64() % 3);
      d[i] = side == 0 ? edge : (side == 1 ? std::nextafter(edge, 0.0) : std::nextafter(edge, 1.0));
      d[i] = std::max(d[i], 0.0);
    }
    if (i % 29 == 0) d[i] = 0;
    if (i % 1001 == 0) d[i] = rng.uniform(0.5, 20);
  }
  d[3] = 0.025;
  d[4] = std::nextafter(0.025, 1.0);
  for (const bool cut : {false, true}) {
    for (const std::optional<double> histogram_max : {std::optional<double>{}, std::optional<double>{top}}) {
      DistanceStatisticsOptions options;
      options.tolerances_mm = {0.01, 0.025, 0.05, 1e-12, 100, 0.6};
      if (cut) options.max_distance_mm = 5.0;
      options.histogram_bins = histogram_max ? bins : 40;
      options.histogram_max_mm = histogram_max;
      std::vector<double> kept;
      for (Eigen::Index i = 0; i < n; ++i) {
        if (!cut || d[i] <= 5.0) kept.push_back(d[i]);
      }
      const double W = static_cast<double>(kept.size());
      const double h_top = histogram_max ? *histogram_max : *std::max_element(kept.begin(), kept.end());
      std::vector<std::int64_t> counts(static_cast<std::size_t>(options.histogram_bins), 0);
      for (const double x : kept) {
        if (x > h_top) continue;
        const auto b = static_cast<std::size_t>(std::floor(x / h_top * options.histogram_bins));
        ++counts[std::min(b, counts.size() - 1)];
      }
      on_threads([&](int threads) {
        const DistanceStatistics s = distance_statistics(d, nullptr, nullptr, options);
        ASSERT_EQ(s.share_within.size(), options.tolerances_mm.size());
        for (std::size_t j = 0; j < options.tolerances_mm.size(); ++j) {
          const double t = options.tolerances_mm[j];
          const auto within = std::count_if(kept.begin(), kept.end(), [t](double x) { return x <= t; });
          EXPECT_EQ(s.share_within[j], static_cast<double>(within) / W) << t << " threads " << threads;
        }
        EXPECT_EQ(s.histogram.counts, counts) << "cut " << cut << " threads " << threads;
        for (std::size_t b = 0; b < counts.size(); ++b) {
          EXPECT_EQ(s.histogram.weight_fractions[b], static_cast<double>(counts[b]) / W);
        }
        EXPECT_EQ(s.summary.count, static_cast<std::int64_t>(kept.size()));
      });
    }
  }
}

TEST(DistanceStatistics, RejectsNegativeDistancesAndBadOptions) {
  EXPECT_THROW(distance_statistics(vec({0.1, -0.1})), InvalidInput);
  DistanceStatisticsOptions options;
  options.histogram_bins = 0;
  EXPECT_THROW(distance_statistics(vec({0.1}), nullptr, nullptr, options), InvalidInput);
  options = {};
  options.tolerances_mm = {-1};
  EXPECT_THROW(distance_statistics(vec({0.1}), nullptr, nullptr, options), InvalidInput);
}

}  // namespace
}  // namespace osteon::metrics
