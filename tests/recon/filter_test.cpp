#include "osteon/recon/filter.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "osteon/core/error.h"
#include "osteon/core/io.h"
#include "osteon/core/rng.h"
#include "osteon/recon/clean.h"
#include "osteon/sim/virtual_scanner.h"
#include "test_paths.h"

namespace osteon::recon {
namespace {

// A virtual-scanner pass of the tibia at 1 mm spacing (as clean_test.cpp), simulated once.
const sim::ScanSimResult& tibia_scan() {
  static std::unique_ptr<sim::ScanSimResult> scan;
  if (!scan) {
    const TriMesh mesh = read_mesh(test::fixture_path("bones/tibia_L_VHF.ply"));
    sim::ScanSimOptions o;
    o.seed = 11;
    o.spacing_mm = 1.0;
    scan = std::make_unique<sim::ScanSimResult>(sim::simulate_scan(mesh, o));
  }
  return *scan;
}

CleanOptions clean_options() {
  CleanOptions o;
  o.growth_radius_mm = 2.5;
  o.cluster_tolerance_mm = 2.5;
  return o;
}

PointCloud random_cloud(std::int64_t n, std::uint64_t seed) {
  Rng rng(seed);
  PointCloud c;
  c.P.resize(n, 3);
  for (std::int64_t i = 0; i < n; ++i)
    for (int d = 0; d < 3; ++d) c.P(i, d) = rng.uniform(-10.0, 10.0);
  return c;
}

// The outliers clean_scan() leaves (it removes the isolated ones as small clusters; these are
// within its 2.5 mm cluster tolerance of the bone) on both tibia passes at 1 mm spacing.
// Measured (seed 11; k, alpha -> bone lost, outliers removed, pass 1 / pass 2):
//   k 16, alpha 3 (defaults): 2.37 % / 2.81 %, 33/55 / 29/45
//   k 16, alpha 6:            0.35 % / 0.36 %, 10/55 /  7/45
//   k 8,  alpha 5:            0.58 % / 0.60 %, 27/55 / 25/45
//   k 8,  alpha 6:            0.30 % / 0.31 %, 22/55 / 19/45   <- used here
//   k 8,  alpha 8:            0.10 % / 0.09 %,  8/55 /  8/45
// The statistic's upper tail is bone (sparse sampling at grazing incidence, silhouettes), so
// no global threshold removes most of these outliers while losing < 0.5 % of the bone; k 8,
// alpha 6 is the best trade-off measured. Outliers pushed 1-2 mm along the beam are mostly
// kept (3/19 removed with k 16, alpha 3), as are some pushed through a thin wall.
TEST(StatisticalOutliers, TibiaPassRemovesOutliersAndKeepsBone) {
  const sim::ScanSimResult& scan = tibia_scan();
  for (const sim::ScanPass& pass : scan.passes) {
    const CleanResult clean = clean_scan(pass.cloud, clean_options());
    OutlierOptions so;
    so.k = 8;
    so.alpha = 6.0;
    const OutlierResult r = remove_statistical_outliers(clean.cloud, so);
    ASSERT_EQ(r.mean_distance_mm.size(), clean.kept.size());
    std::vector<bool> kept(clean.kept.size(), false);
    for (std::int64_t i : r.kept) kept[static_cast<std::size_t>(i)] = true;
    // Tally by truth label; outliers also by their push along the beam.
    std::int64_t bone = 0, bone_lost = 0, out = 0, out_removed = 0, far = 0, far_removed = 0, other = 0;
    for (std::size_t j = 0; j < clean.kept.size(); ++j) {
      const std::size_t i = static_cast<std::size_t>(clean.kept[j]);
      const int label = pass.truth.label[i];
      if (label == static_cast<int>(sim::ScanLabel::Bone)) {
        ++bone;
        if (!kept[j]) ++bone_lost;
      } else if (label == static_cast<int>(sim::ScanLabel::Outlier)) {
        ++out;
        if (!kept[j]) ++out_removed;
        if (std::abs(pass.truth.beam_offset_mm[static_cast<Eigen::Index>(i)]) > 3.0) {
          ++far;
          if (!kept[j]) ++far_removed;
        }
      } else {
        ++other;
      }
    }
    const double bone_lost_share = static_cast<double>(bone_lost) / static_cast<double>(bone);
    const double out_share = out == 0 ? 1.0 : static_cast<double>(out_removed) / static_cast<double>(out);
    const double far_share = far == 0 ? 1.0 : static_cast<double>(far_removed) / static_cast<double>(far);
    std::printf(
        "[ filter   ] tibia pass %d: %lld points after clean; bone lost %lld/%lld (%.4f%%); outliers left by clean "
        "removed %lld/%lld (%.1f%%), pushed > 3 mm %lld/%lld (%.1f%%); other %lld; m %.4f mm, s %.4f mm, "
        "threshold %.4f mm; %.3f s\n",
        pass.index + 1, static_cast<long long>(r.n_input), static_cast<long long>(bone_lost),
        static_cast<long long>(bone), 100.0 * bone_lost_share, static_cast<long long>(out_removed),
        static_cast<long long>(out), 100.0 * out_share, static_cast<long long>(far_removed),
        static_cast<long long>(far), 100.0 * far_share, static_cast<long long>(other), r.statistic_mean_mm,
        r.statistic_sd_mm, r.threshold_mm, r.time_s);
    // Histogram of outliers by push, for the docs.
    std::map<int, std::pair<int, int>> by_push;
    for (std::size_t j = 0; j < clean.kept.size(); ++j) {
      const std::size_t i = static_cast<std::size_t>(clean.kept[j]);
      if (pass.truth.label[i] != static_cast<int>(sim::ScanLabel::Outlier)) continue;
      const int bin = static_cast<int>(std::abs(pass.truth.beam_offset_mm[static_cast<Eigen::Index>(i)]));
      ++by_push[bin].first;
      if (!kept[j]) ++by_push[bin].second;
    }
    for (const auto& [bin, c] : by_push) std::printf("[ filter   ]   push [%d, %d) mm: %d/%d removed\n", bin, bin + 1, c.second, c.first);
    EXPECT_LT(bone_lost_share, 0.005);  // measured 0.30 %, 0.31 %
    EXPECT_GE(out_share, 0.35);         // measured 40 %, 42 %
    EXPECT_EQ(r.n_kept + r.n_removed, r.n_input);
  }
}

// The statistic against a brute-force O(n^2) computation.
TEST(StatisticalOutliers, MeanDistanceMatchesBruteForce) {
  const PointCloud c = random_cloud(300, 5);
  OutlierOptions o;
  o.k = 7;
  const OutlierResult r = remove_statistical_outliers(c, o);
  const std::int64_t n = c.n_points();
  double sum = 0;
  for (std::int64_t i = 0; i < n; ++i) {
    std::vector<double> d;
    for (std::int64_t j = 0; j < n; ++j)
      if (j != i) d.push_back((c.P.row(i) - c.P.row(j)).norm());
    std::sort(d.begin(), d.end());
    double s = 0;
    for (int m = 0; m < o.k; ++m) s += d[static_cast<std::size_t>(m)];
    EXPECT_NEAR(r.mean_distance_mm[static_cast<std::size_t>(i)], s / o.k, 1e-12) << i;
    sum += s / o.k;
  }
  const double mean = sum / static_cast<double>(n);
  double sq = 0;
  for (double d : r.mean_distance_mm) sq += (d - mean) * (d - mean);
  EXPECT_NEAR(r.statistic_mean_mm, mean, 1e-12);
  EXPECT_NEAR(r.statistic_sd_mm, std::sqrt(sq / static_cast<double>(n - 1)), 1e-12);
  EXPECT_DOUBLE_EQ(r.threshold_mm, r.statistic_mean_mm + o.alpha * r.statistic_sd_mm);
  for (std::int64_t i = 0; i < n; ++i) {
    const bool kept = std::binary_search(r.kept.begin(), r.kept.end(), i);
    EXPECT_EQ(kept, !(r.mean_distance_mm[static_cast<std::size_t>(i)] > r.threshold_mm));
  }
}

// A 20 x 20 grid at 1 mm (many equidistant neighbours: nanoflann's tie order must not matter)
// and one point 50 mm above it: exactly that point goes, with all attributes carried.
TEST(StatisticalOutliers, PlanarGridLosesOnlyTheFarPoint) {
  PointCloud c;
  const int side = 20;
  const Eigen::Index n = side * side + 1;
  c.P.resize(n, 3);
  c.N.resize(n, 3);
  c.scalars.push_back({"id", Eigen::VectorXd(n)});
  const Eigen::Index far = 137;
  Eigen::Index row = 0;
  for (Eigen::Index k = 0; k < n; ++k) {
    if (k == far) {
      c.P.row(k) << 9.5, 9.5, 50.0;
    } else {
      c.P.row(k) << static_cast<double>(row % side), static_cast<double>(row / side), 0.0;
      ++row;
    }
    c.N.row(k) << 0, 0, 1;
    c.scalars[0].values[k] = static_cast<double>(k);
  }
  const OutlierResult r = remove_statistical_outliers(c);
  ASSERT_EQ(r.n_removed, 1);
  EXPECT_EQ(r.n_kept, n - 1);
  EXPECT_FALSE(std::binary_search(r.kept.begin(), r.kept.end(), static_cast<std::int64_t>(far)));
  ASSERT_EQ(r.cloud.n_points(), n - 1);
  ASSERT_EQ(r.cloud.N.rows(), n - 1);
  ASSERT_EQ(r.cloud.scalars.size(), 1u);
  for (Eigen::Index k = 0; k < n - 1; ++k) {
    EXPECT_EQ(r.cloud.scalars[0].values[k], static_cast<double>(r.kept[static_cast<std::size_t>(k)]));
    EXPECT_EQ(r.cloud.P(k, 2), 0.0);
  }
}

// Same result on one thread and on all, run twice.
TEST(StatisticalOutliers, DeterministicForAnyThreadCount) {
  PointCloud c = random_cloud(20000, 9);
  for (Eigen::Index i = 0; i < c.P.rows(); i += 997) c.P.row(i) *= 3.0;  // some sparse points
  const OutlierResult a = remove_statistical_outliers(c);
  OutlierResult b;
  {
    tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
    b = remove_statistical_outliers(c);
  }
  const OutlierResult again = remove_statistical_outliers(c);
  EXPECT_GT(a.n_removed, 0);
  for (const OutlierResult* other : std::vector<const OutlierResult*>{&b, &again}) {
    EXPECT_EQ(a.kept, other->kept);
    EXPECT_EQ(a.mean_distance_mm, other->mean_distance_mm);
    EXPECT_EQ(a.threshold_mm, other->threshold_mm);
    EXPECT_EQ(a.statistic_mean_mm, other->statistic_mean_mm);
    EXPECT_EQ(a.statistic_sd_mm, other->statistic_sd_mm);
  }
}

TEST(StatisticalOutliers, BadInputThrows) {
  const PointCloud c = random_cloud(10, 1);
  EXPECT_THROW(remove_statistical_outliers(PointCloud{}), InvalidInput);
  PointCloud nan = c;
  nan.P(3, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(remove_statistical_outliers(nan), InvalidInput);
  OutlierOptions o;
  o.k = 0;
  EXPECT_THROW(remove_statistical_outliers(c, o), InvalidInput);
  o.k = 10;  // k >= n
  EXPECT_THROW(remove_statistical_outliers(c, o), InvalidInput);
  o.k = 9;
  EXPECT_NO_THROW(remove_statistical_outliers(c, o));
  for (double alpha : {-1.0, std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    OutlierOptions bad;
    bad.k = 3;
    bad.alpha = alpha;
    EXPECT_THROW(remove_statistical_outliers(c, bad), InvalidInput) << alpha;
  }
  try {
    OutlierOptions bad;
    bad.k = 0;
    check_options(bad);
    FAIL();
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("OutlierOptions::k"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace osteon::recon
