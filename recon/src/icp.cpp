#include "detail/option_checks.h"
#include "osteon/recon/icp.h"

#include <Eigen/Cholesky>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "detail/icp_pairs.h"
#include "osteon/core/error.h"

namespace osteon::recon {
namespace {

constexpr double kPi = 3.14159265358979323846;

using detail::number;

void require(bool ok, const char* name, const char* range, double value) {
  detail::require_option(ok, "IcpOptions", name, range, value);
}

using detail::IcpMatcher;
using detail::IcpPairs;

}  // namespace

std::string_view to_string(IcpLoss loss) {
  switch (loss) {
    case IcpLoss::L2: return "l2";
    case IcpLoss::Huber: return "huber";
    case IcpLoss::Tukey: return "tukey";
  }
  return "unknown";
}

void check_options(const IcpOptions& o) {
  const auto finite = [](double v) { return std::isfinite(v); };
  require(finite(o.max_correspondence_distance_mm) && o.max_correspondence_distance_mm > 0,
          "max_correspondence_distance_mm", "a finite number > 0", o.max_correspondence_distance_mm);
  require(finite(o.max_normal_angle_rad) && o.max_normal_angle_rad > 0 && o.max_normal_angle_rad <= kPi,
          "max_normal_angle_rad", "in (0, pi]", o.max_normal_angle_rad);
  require(finite(o.max_tangential_distance_mm) && o.max_tangential_distance_mm >= 0, "max_tangential_distance_mm",
          "a finite number >= 0", o.max_tangential_distance_mm);
  require(finite(o.trim_fraction) && o.trim_fraction >= 0 && o.trim_fraction <= 0.9, "trim_fraction",
          "in [0, 0.9]", o.trim_fraction);
  require(o.loss == IcpLoss::L2 || o.loss == IcpLoss::Huber || o.loss == IcpLoss::Tukey, "loss",
          "l2, huber or tukey", static_cast<double>(o.loss));
  require(finite(o.loss_k) && o.loss_k >= 0, "loss_k", "a finite number >= 0", o.loss_k);
  require(finite(o.min_robust_scale_mm) && o.min_robust_scale_mm > 0, "min_robust_scale_mm",
          "a finite number > 0", o.min_robust_scale_mm);
  require(o.moving_step >= 1, "moving_step", ">= 1", static_cast<double>(o.moving_step));
  require(finite(o.rotation_tolerance_rad) && o.rotation_tolerance_rad > 0, "rotation_tolerance_rad",
          "a finite number > 0", o.rotation_tolerance_rad);
  require(finite(o.translation_tolerance_mm) && o.translation_tolerance_mm > 0, "translation_tolerance_mm",
          "a finite number > 0", o.translation_tolerance_mm);
  require(o.max_iterations >= 1, "max_iterations", ">= 1", o.max_iterations);
  require(finite(o.min_overlap_fraction) && o.min_overlap_fraction >= 0 && o.min_overlap_fraction <= 1,
          "min_overlap_fraction", "in [0, 1]", o.min_overlap_fraction);
  require(o.min_inliers >= 6, "min_inliers", ">= 6", static_cast<double>(o.min_inliers));
}

IcpResult refine_icp(const PointCloud& moving, const PointCloud& fixed, const Eigen::Isometry3d& initial_pose,
                     const IcpOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  check_options(options);
  const Points3 moving_N = detail::checked_unit_normals(moving, "recon::refine_icp", "moving", false);
  const Points3 fixed_N = detail::checked_unit_normals(fixed, "recon::refine_icp", "fixed", true);
  if (!initial_pose.matrix().allFinite()) throw InvalidInput("recon::refine_icp: the initial pose is not finite");
  const Eigen::Matrix3d R0 = initial_pose.linear();
  if (!((R0.transpose() * R0 - Eigen::Matrix3d::Identity()).norm() < 1e-6 && R0.determinant() > 0))
    throw InvalidInput("recon::refine_icp: the initial pose is not a rigid motion (rotation part not orthonormal)");

  const IcpMatcher matcher(moving, moving_N, fixed, fixed_N, options);
  IcpResult result;
  result.n_moving_used = matcher.n_samples();
  result.fixed_spacing_mm = matcher.spacing_mm();
  result.tangential_gate_mm = matcher.tangential_gate_mm();
  const double n_used = static_cast<double>(result.n_moving_used);
  Eigen::Isometry3d T = initial_pose;
  IcpPairs pairs;
  bool steps_converged = false;
  bool failed = false;
  // Recent iterates, newest last, to recognise a limit cycle (see below). Periods up to 8: a
  // period-5 cycle of 2.4e-7 rad was seen on a 0.27 mm fibula pair (docs/recon.md, "Pose accuracy
  // on the fixture bones"), which a window of 4 let run into max_iterations.
  constexpr int kMaxCyclePeriod = 8;
  std::vector<Eigen::Isometry3d> recent{T};
  // The robust scale never grows from one iteration to the next: re-estimated freely, it is
  // coupled to the pose (the pose moves the median residual, the scale moves the weights and so
  // the pose) and the two can flip between two states forever (docs/recon.md, "Stop").
  double scale_cap = std::numeric_limits<double>::infinity();
  for (int it = 0; it < options.max_iterations; ++it) {
    matcher.match(T, pairs, scale_cap);
    scale_cap = pairs.scale_mm;
    IcpIteration step;
    step.n_pairs = pairs.n_pairs;
    step.n_inliers = pairs.n_inliers;
    step.overlap_fraction = static_cast<double>(pairs.n_pairs) / n_used;
    step.robust_scale_mm = pairs.scale_mm;
    step.rms_mm = pairs.rms_mm;
    if (pairs.n_inliers < options.min_inliers) {
      result.history.push_back(step);
      result.diagnostics.push_back(
          {"recon.icp.no_overlap", "iteration " + std::to_string(it + 1) + ": " + std::to_string(pairs.n_inliers) +
                                       " inlier pairs of " + std::to_string(result.n_moving_used) +
                                       " moving points (min_inliers " + std::to_string(options.min_inliers) +
                                       ", max_correspondence_distance_mm " +
                                       number(options.max_correspondence_distance_mm) +
                                       "): the clouds do not overlap under this pose"});
      failed = true;
      break;
    }
    // Linearise about the weighted centroid c of the inliers (conditioning):
    // x -> R (x - c) + c + t with R ~ I + [omega]x; residual r + omega . ((p - c) x n) + t . n.
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    double w_sum = 0;
    for (std::size_t k = 0; k < pairs.r.size(); ++k) {
      c += pairs.w[k] * pairs.p[k];
      w_sum += pairs.w[k];
    }
    c /= w_sum;
    Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> b = Eigen::Matrix<double, 6, 1>::Zero();
    for (std::size_t k = 0; k < pairs.r.size(); ++k) {
      if (pairs.w[k] == 0) continue;
      Eigen::Matrix<double, 6, 1> J;
      J.head<3>() = (pairs.p[k] - c).cross(pairs.n[k]);
      J.tail<3>() = pairs.n[k];
      A.selfadjointView<Eigen::Lower>().rankUpdate(J, pairs.w[k]);
      b += pairs.w[k] * pairs.r[k] * J;
    }
    A.triangularView<Eigen::StrictlyUpper>() = A.transpose();
    const Eigen::LDLT<Eigen::Matrix<double, 6, 6>> ldlt(A);
    const Eigen::Matrix<double, 6, 1> x = ldlt.solve(-b);
    // Degenerate: a direction the pairs do not constrain (a plane, a cylinder), seen as a tiny
    // pivot relative to the largest (rotation pivots scaled by the squared spread).
    const Eigen::VectorXd d = ldlt.vectorD();
    const double d_max = d.cwiseAbs().maxCoeff();
    if (ldlt.info() != Eigen::Success || !x.allFinite() || !(d.minCoeff() > 1e-12 * d_max)) {
      result.history.push_back(step);
      result.diagnostics.push_back({"recon.icp.degenerate",
                                    "iteration " + std::to_string(it + 1) +
                                        ": the point-to-plane normal equations are singular (the overlap does "
                                        "not constrain all six degrees of freedom)"});
      failed = true;
      break;
    }
    const Eigen::Vector3d omega = x.head<3>(), t = x.tail<3>();
    const double angle = omega.norm();
    Eigen::Isometry3d dT = Eigen::Isometry3d::Identity();
    if (angle > 0) dT.linear() = Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix();
    dT.translation() = c + t - dT.linear() * c;
    T = dT * T;
    // Re-orthonormalise against drift over many steps.
    T.linear() = Eigen::Quaterniond(T.linear()).normalized().toRotationMatrix();
    step.rotation_step_rad = angle;
    step.translation_step_mm = t.norm();
    result.history.push_back(step);
    result.iterations = it + 1;
    if (angle < options.rotation_tolerance_rad && t.norm() < options.translation_tolerance_mm) {
      steps_converged = true;
      break;
    }
    // A limit cycle: the correspondence set can flip between two (or a few) discrete states at a
    // gate, trim or nearest-point boundary, and the iterates then alternate forever with steps of
    // constant size (seen on Stanford's bun045 onto bun000: 1.8e-7 rad, period 2). When the pose
    // comes back within the tolerances to where it was k = 2..8 steps ago, further steps cannot
    // move it: the minimum is reached up to the cycle's amplitude, which is reported.
    recent.push_back(T);
    if (recent.size() > kMaxCyclePeriod + 1) recent.erase(recent.begin());
    for (int k = 2; k <= kMaxCyclePeriod && k < static_cast<int>(recent.size()); ++k) {
      const Eigen::Isometry3d D = T * recent[recent.size() - 1 - static_cast<std::size_t>(k)].inverse();
      const double d_angle = Eigen::AngleAxisd(D.linear()).angle();
      const double d_move = (D * c - c).norm();  // at the inliers' centroid, like the step
      if (d_angle < options.rotation_tolerance_rad && d_move < options.translation_tolerance_mm) {
        result.cycle_period = k;
        steps_converged = true;
        break;
      }
    }
    if (steps_converged) break;
  }
  result.pose = T;
  if (!failed) {
    matcher.match(T, pairs, scale_cap);
    result.rms_mm = pairs.rms_mm;
    result.overlap_fraction = static_cast<double>(pairs.n_pairs) / n_used;
    result.n_inliers = pairs.n_inliers;
    result.robust_scale_mm = pairs.scale_mm;
    if (!steps_converged) {
      const IcpIteration& last = result.history.back();
      result.diagnostics.push_back(
          {"recon.icp.not_converged",
           "no convergence in max_iterations " + std::to_string(options.max_iterations) + ": last step rotated " +
               number(last.rotation_step_rad) + " rad (tolerance " + number(options.rotation_tolerance_rad) +
               ") and translated " + number(last.translation_step_mm) + " mm (tolerance " +
               number(options.translation_tolerance_mm) + ")"});
    }
    if (result.overlap_fraction < options.min_overlap_fraction) {
      result.diagnostics.push_back({"recon.icp.low_overlap",
                                    "only " + number(result.overlap_fraction) +
                                        " of the moving points have a correspondence within " +
                                        number(options.max_correspondence_distance_mm) +
                                        " mm at the final pose (min_overlap_fraction " +
                                        number(options.min_overlap_fraction) + ")"});
    }
    if (result.n_inliers < options.min_inliers) {
      result.diagnostics.push_back({"recon.icp.no_overlap", std::to_string(result.n_inliers) +
                                                                " inlier pairs at the final pose (min_inliers " +
                                                                std::to_string(options.min_inliers) + ")"});
    }
    result.converged = result.diagnostics.empty();
  }
  result.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

}  // namespace osteon::recon
