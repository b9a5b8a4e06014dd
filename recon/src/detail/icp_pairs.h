// The correspondence step of point-to-plane ICP (closest points, gates, trimming, robust
// weights), shared by refine_icp (icp.cpp) and the joint refinement of several passes
// (joint_align.cpp), so that both use the same pairs for the same pose. docs/recon.md, "ICP
// refinement", describes every rule.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstdint>
#include <limits>
#include <vector>

#include "detail/kd_tree.h"
#include "osteon/core/mesh.h"
#include "osteon/recon/icp.h"

namespace osteon::recon::detail {

/// Checks one cloud's positions and (if present) normals; returns unit normals (empty if none).
/// Messages start with `who` ("recon::refine_icp") and name the cloud (`which`) and the point.
Points3 checked_unit_normals(const PointCloud& cloud, const char* who, const char* which, bool normals_required);

/// The correspondences of the moving samples under one pose, gated, trimmed and weighted.
struct IcpPairs {
  std::vector<Eigen::Vector3d> p;  ///< moving sample in the fixed frame
  std::vector<Eigen::Vector3d> n;  ///< unit residual direction (fixed normal, or the symmetric one)
  std::vector<double> r;           ///< (p - q) . n [mm]
  std::vector<double> w;           ///< robust weight (0: trimmed or outlier)
  std::vector<Eigen::Index> moving_row, fixed_row;  ///< the pair's points in their clouds
  std::int64_t n_pairs = 0, n_inliers = 0;
  double scale_mm = 0, rms_mm = 0;
};

class IcpMatcher {
 public:
  /// The clouds and normal arrays must outlive the matcher (unit normals, as
  /// checked_unit_normals returns them; moving_N may be empty).
  IcpMatcher(const PointCloud& moving, const Points3& moving_N, const PointCloud& fixed, const Points3& fixed_N,
             const IcpOptions& options);

  double spacing_mm() const { return spacing_mm_; }
  double tangential_gate_mm() const { return tangential_gate_mm_; }
  double loss_k() const { return k_; }
  std::int64_t n_samples() const { return static_cast<std::int64_t>(samples_.size()); }

  /// The pairs under x_fixed = T x_moving, with the robust scale capped at max_scale_mm
  /// (refine_icp passes the previous iteration's scale). Thread-safe (const).
  void match(const Eigen::Isometry3d& T, IcpPairs& out,
             double max_scale_mm = std::numeric_limits<double>::infinity()) const;

 private:
  const PointCloud& moving_;
  const Points3& moving_N_;
  const PointCloud& fixed_;
  const Points3& fixed_N_;
  IcpOptions o_;
  RadiusIndex index_;
  std::vector<Eigen::Index> samples_;
  double k_ = 4.685, cos_max_ = 0, spacing_mm_ = 0, tangential_gate_mm_ = 0;
};

}  // namespace osteon::recon::detail
