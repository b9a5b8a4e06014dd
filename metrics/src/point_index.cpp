// The nanoflann bridge: the only file of osteon_metrics that includes nanoflann (1.4.3, Debian).
#include "osteon/metrics/point_index.h"

#include <nanoflann.hpp>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <utility>

#include "osteon/core/error.h"

namespace osteon::metrics {
namespace {

// nanoflann reads points through this adaptor: rows of the row-major copy, no conversion.
struct CloudAdaptor {
  const Points3* P = nullptr;
  std::size_t kdtree_get_point_count() const { return static_cast<std::size_t>(P->rows()); }
  double kdtree_get_pt(std::uint32_t i, std::size_t d) const {
    return (*P)(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(d));
  }
  template <class Box>
  bool kdtree_get_bbox(Box&) const {
    return false;  // let nanoflann compute it
  }
};

// L2_Simple_Adaptor sums dx², dy², dz² in that order, the formula of the header comment;
// its distances are squared [mm²].
using Metric = nanoflann::L2_Simple_Adaptor<double, CloudAdaptor, double, std::uint32_t>;
using Tree = nanoflann::KDTreeSingleIndexAdaptor<Metric, CloudAdaptor, 3, std::uint32_t>;

// nanoflann only offers a point to a result set when its squared distance is strictly below
// worstDist(), and prunes a cell when the cell's (incrementally rounded) squared distance
// exceeds it. To see every point at exactly the current bound (ties, duplicates, the closed
// ball), the bound we give it is inflated a little; the result sets then compare exactly.
double inflate(double bound_sq) {
  return bound_sq + bound_sq * 1e-9 + std::numeric_limits<double>::denorm_min();
}

// The nearest point, ties to the lowest index (nanoflann's KNNResultSet keeps the first found).
class NearestResult {
 public:
  bool addPoint(double dist_sq, std::uint32_t index) {
    if (dist_sq < best_sq_ || (dist_sq == best_sq_ && index < best_index_)) {
      best_sq_ = dist_sq;
      best_index_ = index;
      worst_ = inflate(best_sq_);
    }
    return true;
  }
  double worstDist() const { return worst_; }
  bool full() const { return true; }
  double best_sq() const { return best_sq_; }
  std::uint32_t best_index() const { return best_index_; }

 private:
  double best_sq_ = std::numeric_limits<double>::infinity();
  std::uint32_t best_index_ = std::numeric_limits<std::uint32_t>::max();
  double worst_ = std::numeric_limits<double>::infinity();
};

// Points in the closed ball of squared radius radius_sq; counts, or collects when given a vector.
class BallResult {
 public:
  BallResult(double radius_sq, std::vector<std::pair<double, std::uint32_t>>* found)
      : radius_sq_(radius_sq), worst_(inflate(radius_sq)), found_(found) {}
  bool addPoint(double dist_sq, std::uint32_t index) {
    if (dist_sq <= radius_sq_) {
      ++count_;
      if (found_) found_->emplace_back(dist_sq, index);
    }
    return true;
  }
  double worstDist() const { return worst_; }
  bool full() const { return true; }
  std::int64_t count() const { return count_; }

 private:
  double radius_sq_, worst_;
  std::vector<std::pair<double, std::uint32_t>>* found_;
  std::int64_t count_ = 0;
};

void check_query(const Eigen::Vector3d& q, Eigen::Index row, const char* what) {
  if (!q.allFinite()) {
    throw InvalidInput(std::string("metrics::PointIndex::") + what + ": query " + std::to_string(row) +
                       " is not finite");
  }
}

void check_radius(double radius_mm, const char* what) {
  if (!(radius_mm >= 0) || !std::isfinite(radius_mm)) {
    throw InvalidInput(std::string("metrics::PointIndex::") + what + ": radius_mm must be finite and >= 0, got " +
                       std::to_string(radius_mm));
  }
}

}  // namespace

struct PointIndex::Impl {
  Points3 P;
  CloudAdaptor adaptor;
  std::unique_ptr<Tree> tree;

  Neighbor nearest(const Eigen::Vector3d& q) const {
    NearestResult result;
    tree->findNeighbors(result, q.data(), nanoflann::SearchParams(32, 0.0f, false));
    Neighbor n;
    n.index = static_cast<std::int32_t>(result.best_index());
    n.distance_sq_mm2 = result.best_sq();
    n.distance_mm = std::sqrt(n.distance_sq_mm2);
    return n;
  }
  std::int64_t count(const Eigen::Vector3d& q, double radius_mm,
                     std::vector<std::pair<double, std::uint32_t>>* found) const {
    if (P.rows() == 0) return 0;
    BallResult result(radius_mm * radius_mm, found);
    tree->findNeighbors(result, q.data(), nanoflann::SearchParams(32, 0.0f, false));
    return result.count();
  }
};

PointIndex::PointIndex(const Eigen::Ref<const Points3>& points) : impl_(std::make_unique<Impl>()) {
  if (points.rows() >= std::numeric_limits<std::int32_t>::max()) {
    throw InvalidInput("metrics::PointIndex: " + std::to_string(points.rows()) +
                       " points, more than the 2^31 - 2 an index holds");
  }
  for (Eigen::Index i = 0; i < points.rows(); ++i) {
    if (!points.row(i).allFinite()) {
      throw InvalidInput("metrics::PointIndex: point " + std::to_string(i) + " is not finite");
    }
  }
  impl_->P = points;
  impl_->adaptor.P = &impl_->P;
  // Leaves of 10 points: nanoflann's default, near the best for 3-D nearest-neighbour queries.
  impl_->tree = std::make_unique<Tree>(3, impl_->adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(10));
}

PointIndex::~PointIndex() = default;
PointIndex::PointIndex(PointIndex&&) noexcept = default;
PointIndex& PointIndex::operator=(PointIndex&&) noexcept = default;

Eigen::Index PointIndex::size() const { return impl_->P.rows(); }
const Points3& PointIndex::points() const { return impl_->P; }

Neighbor PointIndex::nearest_one(const Eigen::Vector3d& query_mm) const {
  if (size() == 0) throw InvalidInput("metrics::PointIndex::nearest: the index holds no points");
  check_query(query_mm, 0, "nearest");
  return impl_->nearest(query_mm);
}

NearestPoints PointIndex::nearest(const Eigen::Ref<const Points3>& queries_mm) const {
  if (size() == 0) throw InvalidInput("metrics::PointIndex::nearest: the index holds no points");
  const Eigen::Index n = queries_mm.rows();
  for (Eigen::Index i = 0; i < n; ++i) check_query(queries_mm.row(i).transpose(), i, "nearest");
  NearestPoints out;
  out.index.resize(n);
  out.distance_mm.resize(n);
  // Each query writes only its own row: the result is the same for any split among threads.
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n, 256), [&](const tbb::blocked_range<Eigen::Index>& r) {
    for (Eigen::Index i = r.begin(); i < r.end(); ++i) {
      const Neighbor nb = impl_->nearest(queries_mm.row(i).transpose());
      out.index[i] = nb.index;
      out.distance_mm[i] = nb.distance_mm;
    }
  });
  return out;
}

std::int64_t PointIndex::count_within_one(const Eigen::Vector3d& query_mm, double radius_mm) const {
  check_radius(radius_mm, "count_within");
  check_query(query_mm, 0, "count_within");
  return impl_->count(query_mm, radius_mm, nullptr);
}

Eigen::VectorXi PointIndex::count_within(const Eigen::Ref<const Points3>& queries_mm, double radius_mm) const {
  check_radius(radius_mm, "count_within");
  const Eigen::Index n = queries_mm.rows();
  for (Eigen::Index i = 0; i < n; ++i) check_query(queries_mm.row(i).transpose(), i, "count_within");
  Eigen::VectorXi out(n);
  tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, n, 256), [&](const tbb::blocked_range<Eigen::Index>& r) {
    for (Eigen::Index i = r.begin(); i < r.end(); ++i) {
      out[i] = static_cast<int>(impl_->count(queries_mm.row(i).transpose(), radius_mm, nullptr));
    }
  });
  return out;
}

std::vector<std::int32_t> PointIndex::within(const Eigen::Vector3d& query_mm, double radius_mm) const {
  check_radius(radius_mm, "within");
  check_query(query_mm, 0, "within");
  std::vector<std::pair<double, std::uint32_t>> found;
  impl_->count(query_mm, radius_mm, &found);
  std::sort(found.begin(), found.end());  // (squared distance, index): unique keys
  std::vector<std::int32_t> out;
  out.reserve(found.size());
  for (const auto& [d, i] : found) out.push_back(static_cast<std::int32_t>(i));
  return out;
}

}  // namespace osteon::metrics
