// osteon::recon: ICP refinement of a rigid pose between two scan passes (issue 4, stage 2).
//
// Point-to-plane ICP (Chen & Medioni 1992; Besl & McKay 1992 for the iteration) from an
// initial pose (e.g. align_landmarks): closest-point pairs against the fixed cloud's normals,
// gated by a maximum distance, a tangential offset and a normal agreement, optionally
// trimmed, weighted by a robust loss whose scale comes from the MAD of the residuals (and never
// grows from one iteration to the next, so that scale and pose cannot chase each other), and
// solved by Gauss-Newton on the small-angle linearisation (6x6 normal equations, LDLT; Rusinkiewicz & Levoy 2001).
// Serial and deterministic. docs/recon.md describes every option and every reported number.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstdint>
#include <string_view>
#include <vector>

#include "osteon/core/diagnostic.h"
#include "osteon/core/mesh.h"

namespace osteon::recon {

/// The loss applied to the point-to-plane residuals r (scale s = robust_scale_mm).
enum class IcpLoss : std::uint8_t {
  L2 = 0,     ///< weight 1 (plain least squares)
  Huber = 1,  ///< weight min(1, k s / |r|)
  Tukey = 2,  ///< weight (1 - (r / (k s))^2)^2 for |r| < k s, else 0 (redescending)
};
/// "l2", "huber", "tukey".
std::string_view to_string(IcpLoss loss);

/// Every parameter of refine_icp(); check_options() enforces the ranges.
struct IcpOptions {
  /// Pairs farther apart than this (closest-point distance) have no correspondence: the
  /// non-overlapping parts [mm]; > 0. Must exceed the initial pose's error on the surface.
  double max_correspondence_distance_mm = 5.0;
  /// When both clouds have normals, pairs whose normals (the moving one carried by the current
  /// pose) differ by more than this are rejected (the other side of a thin part) [rad]; in
  /// (0, pi]; pi disables the test.
  double max_normal_angle_rad = 45.0 * 3.14159265358979323846 / 180.0;
  /// Pairs whose offset p - q has a component along the fixed surface (perpendicular to the
  /// fixed normal) longer than this are rejected [mm]: a moving point beyond the edge of the
  /// fixed cloud pairs with an edge point far to its side (Turk & Levoy 1994 reject pairs on
  /// the mesh boundary for the same reason). 0 (default): 2 times the fixed cloud's point
  /// spacing (IcpResult::fixed_spacing_mm); >= 0.
  double max_tangential_distance_mm = 0.0;
  /// When both clouds have normals, measure each residual along the normalised sum of the two
  /// normals (the moving one carried by the current pose) instead of the fixed normal alone:
  /// the symmetric objective of Rusinkiewicz (2019), whose minimum is not pulled by the fixed
  /// normals' estimation noise. Gates (normal angle, tangential offset) still use the fixed
  /// normal.
  bool symmetric_normals = true;
  /// After gating, the worst trim_fraction of the pairs by |residual| are dropped (trimmed
  /// ICP); in [0, 0.9].
  double trim_fraction = 0.0;
  IcpLoss loss = IcpLoss::Tukey;
  /// Tuning constant k of the loss in units of the robust scale; 0 picks the usual 95 %
  /// efficiency value (Huber 1.345, Tukey 4.685); >= 0.
  double loss_k = 0.0;
  /// The robust scale is s = max(1.4826 * median |r|, min_robust_scale_mm) over the gated,
  /// trimmed pairs [mm], capped by the previous iteration's s; > 0. The floor keeps an exact fit
  /// (r -> 0) from collapsing the scale.
  double min_robust_scale_mm = 0.005;
  /// Use every k-th moving point (0, k, 2k, ...): deterministic subsampling; >= 1.
  std::int64_t moving_step = 1;
  /// Stop (converged) when an iteration's increment rotates by less than this [rad] and
  /// translates (the moving points' centroid) by less than translation_tolerance_mm; > 0.
  double rotation_tolerance_rad = 1e-8;
  double translation_tolerance_mm = 1e-6;
  int max_iterations = 100;  ///< >= 1; reaching it without convergence is a failure
  /// The result is a failure when fewer than this share of the (subsampled) moving points have
  /// a correspondence at the final pose; in [0, 1].
  double min_overlap_fraction = 0.1;
  /// ... or when fewer pairs than this are inliers (non-zero weight) at any iteration; >= 6.
  std::int64_t min_inliers = 50;
};

/// Throws InvalidInput naming the first option out of range, e.g.
/// "IcpOptions::max_correspondence_distance_mm must be a finite number > 0, got 0".
void check_options(const IcpOptions& options);

/// One ICP iteration: the pairs it used and the increment it applied.
struct IcpIteration {
  std::int64_t n_pairs = 0;      ///< pairs within the distance, tangential and normal gates
  std::int64_t n_inliers = 0;    ///< pairs kept after trimming with non-zero weight
  double overlap_fraction = 0;   ///< n_pairs / moving points used
  double robust_scale_mm = 0;    ///< s [mm]
  double rms_mm = 0;             ///< RMS point-to-plane residual over the inliers, before the step [mm]
  double rotation_step_rad = 0;  ///< angle of the increment's rotation [rad]
  double translation_step_mm = 0;  ///< displacement of the inliers' centroid by the increment [mm]
};

struct IcpResult {
  /// Maps the moving cloud into the fixed frame: x_fixed = pose * x_moving. Meaningless when
  /// converged is false (the last iterate, kept for diagnosis).
  Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
  int iterations = 0;  ///< Gauss-Newton steps taken
  /// True only when the increments fell below both tolerances within max_iterations (or the
  /// iterates settled into a limit cycle smaller than the tolerances, see cycle_period), and the
  /// final overlap and inlier count reach their minimums. False: see diagnostics.
  bool converged = false;
  /// 0: the last step fell below the tolerances. k in 2..8: the pose came back, within the
  /// tolerances, to where it was k steps before (the correspondences flip between k sets at a
  /// gate or trim boundary); the last iterate is kept, and history's last step
  /// sizes are the cycle's amplitude.
  int cycle_period = 0;
  // Evaluated at the final pose (pairs recomputed there).
  double rms_mm = 0;            ///< RMS point-to-plane residual over the inliers [mm]
  double overlap_fraction = 0;  ///< share of the moving points used with a correspondence
  std::int64_t n_inliers = 0;   ///< pairs with non-zero weight after gating and trimming
  std::int64_t n_moving_used = 0;  ///< moving points used (after moving_step)
  double robust_scale_mm = 0;   ///< the loss scale s at the final pose [mm]
  /// The fixed cloud's point spacing [mm]: sqrt(pi / 8) times the median distance to the 8th
  /// nearest other point over up to 2000 evenly strided fixed points (the spacing 1/sqrt(density)
  /// of a uniform surface sample of that density; overlapping views put near-duplicates far
  /// closer than this). And the tangential gate used [mm].
  double fixed_spacing_mm = 0;
  double tangential_gate_mm = 0;
  std::vector<IcpIteration> history;  ///< one entry per iteration
  double time_s = 0;            ///< wall clock [s] (the only non-deterministic field)
  /// Failures: "recon.icp.no_overlap" (too few inliers), "recon.icp.low_overlap",
  /// "recon.icp.not_converged", "recon.icp.degenerate" (singular normal equations).
  Diagnostics diagnostics;
};

/// Refines the pose of `moving` onto `fixed` by robust, trimmed point-to-plane ICP.
///
/// @param moving #M×3 positions [mm]; normals (#M×3) optional, used for the normal gate.
/// @param fixed  #F×3 positions [mm] with #F×3 normals (need not be unit; normalised here).
/// @param initial_pose maps moving into fixed (e.g. LandmarkAlignResult::fixed_from_moving).
/// Throws InvalidInput for an empty cloud, fixed normals missing, a normal array of the wrong
/// size, a non-finite coordinate or normal, a zero normal, a non-finite initial pose or bad
/// options. A failure to align (no overlap, not converged, degenerate) is not thrown: it returns
/// converged = false with a diagnostic saying why. Serial and deterministic: same input, same
/// result, bit for bit (time_s aside).
/// Complexity: O(F log F) to build the k-d tree, then O(M/k log F) per iteration.
IcpResult refine_icp(const PointCloud& moving, const PointCloud& fixed, const Eigen::Isometry3d& initial_pose,
                     const IcpOptions& options = {});

}  // namespace osteon::recon
