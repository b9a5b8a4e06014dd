// PointIndex (nanoflann k-d tree) against brute force: nearest with lowest-index ties, radius counts.
#include "osteon/metrics/point_index.h"

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>
#include <vector>

#include "osteon/core/error.h"
#include "osteon/core/rng.h"

namespace osteon::metrics {
namespace {

// The documented formula: dx² + dy² + dz² in that order, in double.
double dist_sq(const Points3& P, Eigen::Index i, const Eigen::Vector3d& q) {
  const double dx = q.x() - P(i, 0), dy = q.y() - P(i, 1), dz = q.z() - P(i, 2);
  return dx * dx + dy * dy + dz * dz;
}

std::pair<Eigen::Index, double> brute_nearest(const Points3& P, const Eigen::Vector3d& q) {
  Eigen::Index best = -1;
  double best_sq = std::numeric_limits<double>::infinity();
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    const double d = dist_sq(P, i, q);
    if (d < best_sq) {  // strict: the first (lowest) index wins ties
      best_sq = d;
      best = i;
    }
  }
  return {best, best_sq};
}

std::vector<std::int32_t> brute_within(const Points3& P, const Eigen::Vector3d& q, double r) {
  std::vector<std::pair<double, std::int32_t>> found;
  for (Eigen::Index i = 0; i < P.rows(); ++i) {
    const double d = dist_sq(P, i, q);
    if (d <= r * r) found.emplace_back(d, static_cast<std::int32_t>(i));
  }
  std::sort(found.begin(), found.end());
  std::vector<std::int32_t> out;
  for (const auto& f : found) out.push_back(f.second);
  return out;
}

// A cloud with exact ties: points on an integer grid (many equidistant from grid-aligned
// queries), a block of duplicated points, and random points far from the origin.
Points3 tricky_cloud(std::uint64_t seed) {
  Rng rng(seed);
  std::vector<Eigen::Vector3d> pts;
  for (int x = 0; x < 8; ++x)
    for (int y = 0; y < 8; ++y)
      for (int z = 0; z < 4; ++z) pts.emplace_back(x, y, z);
  for (int k = 0; k < 300; ++k) pts.emplace_back(rng.uniform(-2, 10), rng.uniform(-2, 10), rng.uniform(-2, 6));
  for (int k = 0; k < 50; ++k) pts.push_back(pts[static_cast<std::size_t>(rng.below(pts.size()))]);  // duplicates
  for (int k = 0; k < 200; ++k) {
    pts.emplace_back(700 + rng.uniform(0, 1), -300 + rng.uniform(0, 1), 1200 + rng.uniform(0, 1));
  }
  // Shuffle (Fisher-Yates with our generator) so that duplicates and grid points interleave.
  for (std::size_t i = pts.size() - 1; i > 0; --i) std::swap(pts[i], pts[static_cast<std::size_t>(rng.below(i + 1))]);
  Points3 P(static_cast<Eigen::Index>(pts.size()), 3);
  for (std::size_t i = 0; i < pts.size(); ++i) P.row(static_cast<Eigen::Index>(i)) = pts[i].transpose();
  return P;
}

Points3 tricky_queries(const Points3& P, std::uint64_t seed) {
  Rng rng(seed);
  std::vector<Eigen::Vector3d> q;
  for (Eigen::Index i = 0; i < P.rows(); i += 3) q.push_back(P.row(i).transpose());  // on a point (or its twin)
  for (int x = 0; x < 8; ++x)
    for (int y = 0; y < 8; ++y) q.emplace_back(x + 0.5, y + 0.5, 1.5);  // 8 grid points at the same distance
  for (int x = 0; x < 8; ++x) q.emplace_back(x + 0.5, 3.0, 2.0);        // 2 grid points tie
  for (int k = 0; k < 300; ++k) q.emplace_back(rng.uniform(-5, 13), rng.uniform(-5, 13), rng.uniform(-5, 9));
  for (int k = 0; k < 50; ++k) q.emplace_back(700 + rng.uniform(0, 1), -300 + rng.uniform(0, 1), 1200 + rng.uniform(0, 1));
  q.emplace_back(1e6, -1e6, 1e6);  // far outside
  Points3 Q(static_cast<Eigen::Index>(q.size()), 3);
  for (std::size_t i = 0; i < q.size(); ++i) Q.row(static_cast<Eigen::Index>(i)) = q[i].transpose();
  return Q;
}

TEST(PointIndex, NearestEqualsBruteForceIncludingTiesAndDuplicates) {
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    const Points3 P = tricky_cloud(seed);
    const Points3 Q = tricky_queries(P, seed + 100);
    const PointIndex index(P);
    ASSERT_EQ(index.size(), P.rows());
    const NearestPoints batch = index.nearest(Q);
    int ties = 0;
    for (Eigen::Index k = 0; k < Q.rows(); ++k) {
      const Eigen::Vector3d q = Q.row(k).transpose();
      const auto [i, d_sq] = brute_nearest(P, q);
      const Neighbor one = index.nearest_one(q);
      ASSERT_EQ(one.index, i) << "query " << k << " seed " << seed;
      EXPECT_EQ(one.distance_sq_mm2, d_sq);
      EXPECT_EQ(one.distance_mm, std::sqrt(d_sq));
      EXPECT_EQ(batch.index[k], i);
      EXPECT_EQ(batch.distance_mm[k], std::sqrt(d_sq));
      int at_best = 0;
      for (Eigen::Index j = 0; j < P.rows(); ++j) at_best += dist_sq(P, j, q) == d_sq;
      ties += at_best > 1;
    }
    EXPECT_GT(ties, 50) << "the fixture should exercise exact ties";
  }
}

TEST(PointIndex, RadiusCountsAndListsEqualBruteForceWithClosedBalls) {
  const Points3 P = tricky_cloud(5);
  const Points3 Q = tricky_queries(P, 6);
  const PointIndex index(P);
  for (double r : {0.0, 0.5, 1.0, std::sqrt(2.0), 2.5}) {
    const Eigen::VectorXi counts = index.count_within(Q, r);
    for (Eigen::Index k = 0; k < Q.rows(); ++k) {
      const Eigen::Vector3d q = Q.row(k).transpose();
      const std::vector<std::int32_t> expected = brute_within(P, q, r);
      ASSERT_EQ(counts[k], static_cast<int>(expected.size())) << "query " << k << " r " << r;
      EXPECT_EQ(index.count_within_one(q, r), static_cast<std::int64_t>(expected.size()));
      EXPECT_EQ(index.within(q, r), expected);
    }
  }
  // Radius exactly 1 from a grid point: its 6 (fewer at the border) unit neighbours are on the
  // sphere and count; a duplicate counts once per copy.
  const Points3 grid = (Points3(3, 3) << 0, 0, 0, 1, 0, 0, 1, 0, 0).finished();
  const PointIndex small(grid);
  EXPECT_EQ(small.count_within_one(Eigen::Vector3d(0, 0, 0), 1.0), 3);
  EXPECT_EQ(small.count_within_one(Eigen::Vector3d(0, 0, 0), std::nextafter(1.0, 0.0)), 1);
  EXPECT_EQ(small.nearest_one(Eigen::Vector3d(2, 0, 0)).index, 1);  // tie between rows 1 and 2
}

TEST(PointIndex, LargeRandomCloudAndThreadCountIndependence) {
  Rng rng(42);
  Points3 P(20000, 3);
  for (Eigen::Index i = 0; i < P.rows(); ++i) P.row(i) << rng.uniform(0, 50), rng.uniform(0, 50), rng.uniform(0, 5);
  Points3 Q(2000, 3);
  for (Eigen::Index i = 0; i < Q.rows(); ++i) Q.row(i) << rng.uniform(-5, 55), rng.uniform(-5, 55), rng.uniform(-5, 10);
  const PointIndex index(P);
  NearestPoints one, two;
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 1);
    one = index.nearest(Q);
  }
  {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, 2);
    two = index.nearest(Q);
  }
  EXPECT_TRUE((one.index.array() == two.index.array()).all());
  EXPECT_TRUE((one.distance_mm.array() == two.distance_mm.array()).all());
  for (Eigen::Index k = 0; k < Q.rows(); k += 10) {
    const auto [i, d_sq] = brute_nearest(P, Q.row(k).transpose());
    ASSERT_EQ(one.index[k], i);
    EXPECT_EQ(one.distance_mm[k], std::sqrt(d_sq));
  }
}

TEST(PointIndex, BadInputIsRefusedWithTheProblemNamed) {
  Points3 P = Points3::Zero(4, 3);
  P(2, 1) = std::nan("");
  try {
    PointIndex bad(P);
    ADD_FAILURE() << "accepted a NaN point";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("point 2"), std::string::npos) << e.what();
  }
  const PointIndex empty(Points3(0, 3));
  EXPECT_EQ(empty.size(), 0);
  EXPECT_THROW(empty.nearest_one(Eigen::Vector3d::Zero()), InvalidInput);
  EXPECT_EQ(empty.count_within_one(Eigen::Vector3d::Zero(), 1.0), 0);
  const PointIndex index(Points3::Zero(2, 3));
  EXPECT_THROW(index.nearest_one(Eigen::Vector3d(0, std::nan(""), 0)), InvalidInput);
  EXPECT_THROW(index.count_within_one(Eigen::Vector3d::Zero(), -1.0), InvalidInput);
  EXPECT_THROW(index.within(Eigen::Vector3d::Zero(), std::nan("")), InvalidInput);
  Points3 Q = Points3::Zero(3, 3);
  Q(1, 0) = std::numeric_limits<double>::infinity();
  try {
    index.nearest(Q);
    ADD_FAILURE() << "accepted an infinite query";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("query 1"), std::string::npos) << e.what();
  }
  // Moving keeps the index valid (the tree refers to the moved-with copy).
  PointIndex moved = PointIndex(Points3::Ones(3, 3));
  PointIndex target(Points3::Zero(1, 3));
  target = std::move(moved);
  EXPECT_EQ(target.nearest_one(Eigen::Vector3d(1, 1, 2)).distance_mm, 1.0);
}

}  // namespace
}  // namespace osteon::metrics
