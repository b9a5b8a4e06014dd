#include "detail/icp_pairs.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "osteon/core/error.h"

namespace osteon::recon::detail {
namespace {

constexpr double kPi = 3.14159265358979323846;

std::vector<std::int64_t> all_rows(Eigen::Index n) {
  std::vector<std::int64_t> rows(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) rows[static_cast<std::size_t>(i)] = i;
  return rows;
}

}  // namespace

Points3 checked_unit_normals(const PointCloud& cloud, const char* who, const char* which, bool normals_required) {
  const std::string prefix = std::string(who) + ": the " + which + " cloud ";
  if (cloud.P.rows() == 0) throw InvalidInput(prefix + "is empty");
  if (!cloud.P.allFinite()) {
    for (Eigen::Index i = 0; i < cloud.P.rows(); ++i)
      if (!cloud.P.row(i).allFinite())
        throw InvalidInput(prefix + "has a non-finite coordinate at point " + std::to_string(i));
  }
  if (!cloud.has_normals()) {
    if (normals_required)
      throw InvalidInput(prefix + "has no normals (point-to-plane ICP needs the fixed cloud's normals)");
    return {};
  }
  if (cloud.N.rows() != cloud.P.rows()) {
    throw InvalidInput(prefix + "has " + std::to_string(cloud.N.rows()) + " normals for " +
                       std::to_string(cloud.P.rows()) + " points");
  }
  Points3 N(cloud.N.rows(), 3);
  for (Eigen::Index i = 0; i < cloud.N.rows(); ++i) {
    const Eigen::Vector3d n = cloud.N.row(i).transpose();
    if (!n.allFinite()) throw InvalidInput(prefix + "has a non-finite normal at point " + std::to_string(i));
    const double length = n.norm();
    if (!(length > 1e-12)) throw InvalidInput(prefix + "has a zero normal at point " + std::to_string(i));
    N.row(i) = (n / length).transpose();
  }
  return N;
}

IcpMatcher::IcpMatcher(const PointCloud& moving, const Points3& moving_N, const PointCloud& fixed,
                       const Points3& fixed_N, const IcpOptions& o)
    : moving_(moving), moving_N_(moving_N), fixed_(fixed), fixed_N_(fixed_N), o_(o),
      index_(fixed.P, all_rows(fixed.P.rows())) {
  for (Eigen::Index i = 0; i < moving.P.rows(); i += static_cast<Eigen::Index>(o.moving_step)) samples_.push_back(i);
  k_ = o.loss_k > 0 ? o.loss_k : (o.loss == IcpLoss::Huber ? 1.345 : 4.685);
  cos_max_ = std::cos(o.max_normal_angle_rad);
  // The fixed cloud's spacing: the spacing sqrt(1 / density) of a uniform planar sample with
  // the density seen by the 8th nearest neighbour, sqrt(pi / 8) r_8, with r_8 the median over a
  // strided subsample (overlapping views put near-duplicates closer than the spacing).
  const Eigen::Index n = fixed.P.rows();
  const Eigen::Index stride = std::max<Eigen::Index>(1, n / 2000);
  std::vector<double> r8;
  std::vector<std::uint32_t> positions;
  std::vector<double> d_sq;
  for (Eigen::Index i = 0; i < n; i += stride) {
    index_.nearest_k(fixed.P.row(i).transpose(), 9, positions, d_sq);  // itself and 8 others
    if (d_sq.size() == 9) r8.push_back(std::sqrt(d_sq[8]));
  }
  if (!r8.empty()) {
    const std::size_t mid = r8.size() / 2;
    std::nth_element(r8.begin(), r8.begin() + static_cast<std::ptrdiff_t>(mid), r8.end());
    spacing_mm_ = std::sqrt(kPi / 8.0) * r8[mid];
  }
  tangential_gate_mm_ = o.max_tangential_distance_mm > 0 ? o.max_tangential_distance_mm : 2.0 * spacing_mm_;
}

void IcpMatcher::match(const Eigen::Isometry3d& T, IcpPairs& out, double max_scale_mm) const {
  out = IcpPairs{};
  const double max_sq = o_.max_correspondence_distance_mm * o_.max_correspondence_distance_mm;
  const bool use_normals = moving_N_.rows() > 0 && o_.max_normal_angle_rad < kPi;
  std::vector<double> abs_r;
  for (const Eigen::Index i : samples_) {
    const Eigen::Vector3d p = T * Eigen::Vector3d(moving_.P.row(i).transpose());
    std::uint32_t position = 0;
    double d_sq = 0;
    if (!index_.nearest(p, position, d_sq) || !(d_sq <= max_sq)) continue;
    const Eigen::Index j = static_cast<Eigen::Index>(position);
    Eigen::Vector3d n = fixed_N_.row(j).transpose();
    Eigen::Vector3d m = Eigen::Vector3d::Zero();
    const bool have_moving_normal = moving_N_.rows() > 0;
    if (have_moving_normal) m = T.linear() * Eigen::Vector3d(moving_N_.row(i).transpose());
    if (use_normals && m.dot(n) < cos_max_) continue;
    const Eigen::Vector3d q = fixed_.P.row(j).transpose();
    const double r_fixed = (p - q).dot(n);
    if (tangential_gate_mm_ > 0 && d_sq - r_fixed * r_fixed > tangential_gate_mm_ * tangential_gate_mm_) continue;
    // The normals agree within the gate (or were not compared), so their sum is not small.
    if (o_.symmetric_normals && have_moving_normal && m.dot(n) > 0) n = (n + m).normalized();
    out.p.push_back(p);
    out.n.push_back(n);
    out.r.push_back((p - q).dot(n));
    out.moving_row.push_back(i);
    out.fixed_row.push_back(j);
  }
  out.n_pairs = static_cast<std::int64_t>(out.r.size());
  out.w.assign(out.r.size(), 1.0);
  if (out.r.empty()) return;
  // Trimming: drop the worst trim_fraction by |r| (ties broken by pair order).
  if (o_.trim_fraction > 0) {
    std::vector<std::size_t> order(out.r.size());
    for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
    std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
      const double ra = std::abs(out.r[a]), rb = std::abs(out.r[b]);
      return ra < rb || (ra == rb && a < b);
    });
    const std::size_t keep =
        static_cast<std::size_t>(std::ceil((1.0 - o_.trim_fraction) * static_cast<double>(order.size())));
    for (std::size_t k = keep; k < order.size(); ++k) out.w[order[k]] = 0;
  }
  abs_r.reserve(out.r.size());
  for (std::size_t k = 0; k < out.r.size(); ++k)
    if (out.w[k] > 0) abs_r.push_back(std::abs(out.r[k]));
  const std::size_t mid = abs_r.size() / 2;
  std::nth_element(abs_r.begin(), abs_r.begin() + static_cast<std::ptrdiff_t>(mid), abs_r.end());
  out.scale_mm = std::min(std::max(1.4826 * abs_r[mid], o_.min_robust_scale_mm), max_scale_mm);
  const double c = k_ * out.scale_mm;
  double sum_sq = 0;
  for (std::size_t k = 0; k < out.r.size(); ++k) {
    if (out.w[k] == 0) continue;
    const double a = std::abs(out.r[k]);
    switch (o_.loss) {
      case IcpLoss::L2: break;
      case IcpLoss::Huber: out.w[k] = a <= c ? 1.0 : c / a; break;
      case IcpLoss::Tukey: {
        const double u = a / c;
        out.w[k] = u < 1 ? (1 - u * u) * (1 - u * u) : 0.0;
        break;
      }
    }
    if (out.w[k] > 0) {
      ++out.n_inliers;
      sum_sq += out.r[k] * out.r[k];
    }
  }
  out.rms_mm = out.n_inliers > 0 ? std::sqrt(sum_sq / static_cast<double>(out.n_inliers)) : 0.0;
}

}  // namespace osteon::recon::detail
