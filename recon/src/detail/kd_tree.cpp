// The only file of osteon_recon that includes nanoflann (1.4.3, Debian: SearchParams API).
#include "detail/kd_tree.h"

#include <nanoflann.hpp>

#include <algorithm>
#include <limits>

namespace osteon::recon::detail {
namespace {

// The indexed points, copied contiguously (the subset changes between rules).
struct SubsetAdaptor {
  Points3 Q;
  std::size_t kdtree_get_point_count() const { return static_cast<std::size_t>(Q.rows()); }
  double kdtree_get_pt(std::uint32_t i, std::size_t d) const {
    return Q(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(d));
  }
  template <class Box>
  bool kdtree_get_bbox(Box&) const {
    return false;
  }
};

using Metric = nanoflann::L2_Simple_Adaptor<double, SubsetAdaptor, double, std::uint32_t>;
using Tree = nanoflann::KDTreeSingleIndexAdaptor<Metric, SubsetAdaptor, 3, std::uint32_t>;

// Collects every point with squared distance <= radius_sq (nanoflann offers only those strictly
// below worstDist(), so the bound it sees is nudged up; the comparison here is exact).
class BallCollector {
 public:
  BallCollector(double radius_sq, std::vector<std::uint32_t>& found)
      : radius_sq_(radius_sq),
        worst_(radius_sq + radius_sq * 1e-9 + std::numeric_limits<double>::denorm_min()),
        found_(found) {}
  bool addPoint(double dist_sq, std::uint32_t index) {
    if (dist_sq <= radius_sq_) found_.push_back(index);
    return true;
  }
  double worstDist() const { return worst_; }
  bool full() const { return true; }
  std::size_t size() const { return found_.size(); }

 private:
  double radius_sq_, worst_;
  std::vector<std::uint32_t>& found_;
};

}  // namespace

struct RadiusIndex::Impl {
  std::vector<std::int64_t> rows;
  SubsetAdaptor adaptor;
  std::unique_ptr<Tree> tree;
};

RadiusIndex::RadiusIndex(const Points3& P, std::vector<std::int64_t> rows) : impl_(std::make_unique<Impl>()) {
  impl_->rows = std::move(rows);
  impl_->adaptor.Q.resize(static_cast<Eigen::Index>(impl_->rows.size()), 3);
  for (std::size_t i = 0; i < impl_->rows.size(); ++i)
    impl_->adaptor.Q.row(static_cast<Eigen::Index>(i)) = P.row(impl_->rows[i]);
  impl_->tree = std::make_unique<Tree>(3, impl_->adaptor, nanoflann::KDTreeSingleIndexAdaptorParams(16));
  if (!impl_->rows.empty()) impl_->tree->buildIndex();
}

RadiusIndex::~RadiusIndex() = default;

void RadiusIndex::within(const Eigen::Vector3d& q, double radius_mm, std::vector<std::uint32_t>& found) const {
  found.clear();
  if (impl_->rows.empty()) return;
  BallCollector collector(radius_mm * radius_mm, found);
  const double query[3] = {q.x(), q.y(), q.z()};
  impl_->tree->findNeighbors(collector, query, nanoflann::SearchParams(32, 0, false));
}

bool RadiusIndex::nearest(const Eigen::Vector3d& q, std::uint32_t& position, double& distance_sq) const {
  if (impl_->rows.empty()) return false;
  nanoflann::KNNResultSet<double, std::uint32_t, std::size_t> result(1);
  result.init(&position, &distance_sq);
  const double query[3] = {q.x(), q.y(), q.z()};
  impl_->tree->findNeighbors(result, query, nanoflann::SearchParams(32, 0, false));
  return result.size() == 1;
}

void RadiusIndex::nearest_k(const Eigen::Vector3d& q, std::size_t k, std::vector<std::uint32_t>& positions,
                            std::vector<double>& distances_sq) const {
  k = std::min(k, impl_->rows.size());
  positions.resize(k);
  distances_sq.resize(k);
  if (k == 0) return;
  nanoflann::KNNResultSet<double, std::uint32_t, std::size_t> result(k);
  result.init(positions.data(), distances_sq.data());
  const double query[3] = {q.x(), q.y(), q.z()};
  impl_->tree->findNeighbors(result, query, nanoflann::SearchParams(32, 0, false));
  positions.resize(result.size());
  distances_sq.resize(result.size());
}

std::size_t RadiusIndex::size() const { return impl_->rows.size(); }
std::int64_t RadiusIndex::row(std::uint32_t position) const { return impl_->rows[position]; }

}  // namespace osteon::recon::detail
