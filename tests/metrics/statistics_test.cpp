#include "osteon/metrics/statistics.h"

#include "osteon/core/error.h"
#include "osteon/core/rng.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <limits>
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
