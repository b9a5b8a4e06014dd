// Joint refinement of several passes' poses (joint_align.h): the Ceres bridge. Ceres stays in
// this file (STYLE.md rule 2).
#include "detail/option_checks.h"
#include "osteon/recon/joint_align.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "detail/icp_pairs.h"
#include "osteon/core/error.h"

namespace osteon::recon {
namespace {

constexpr double kPi = 3.14159265358979323846;

using detail::number;

void require(bool ok, const char* name, const char* range, double value) {
  detail::require_option(ok, "JointAlignOptions", name, range, value);
}

bool is_rigid(const Eigen::Isometry3d& T) {
  if (!T.matrix().allFinite()) return false;
  const Eigen::Matrix3d R = T.linear();
  return (R.transpose() * R - Eigen::Matrix3d::Identity()).norm() < 1e-6 && R.determinant() > 0;
}

// One correspondence under the current poses, both sides in the frame of pass 1: the moving
// pass's point p and normal m, the fixed pass's point q and normal n. The unknowns are each
// pass's increment x -> R(omega) (x - c) + c + t about its centroid c (conditioning, as in
// refine_icp); the residual is (p' - q') . d' with d' the fixed normal carried by its increment,
// or the symmetric direction (m' + n') / |m' + n'| (Rusinkiewicz 2019), as refine_icp measures it.
struct PairResidual {
  Eigen::Vector3d p, m, q, n, c_moving, c_fixed;
  bool symmetric = true;

  template <typename T>
  bool operator()(const T* const x_moving, const T* const x_fixed, T* residual) const {
    T pm[3], pf[3], mm[3], nf[3];
    const T dp[3] = {T(p.x() - c_moving.x()), T(p.y() - c_moving.y()), T(p.z() - c_moving.z())};
    const T dq[3] = {T(q.x() - c_fixed.x()), T(q.y() - c_fixed.y()), T(q.z() - c_fixed.z())};
    const T m0[3] = {T(m.x()), T(m.y()), T(m.z())};
    const T n0[3] = {T(n.x()), T(n.y()), T(n.z())};
    ceres::AngleAxisRotatePoint(x_moving, dp, pm);
    ceres::AngleAxisRotatePoint(x_fixed, dq, pf);
    ceres::AngleAxisRotatePoint(x_fixed, n0, nf);
    T d[3];
    if (symmetric) {
      ceres::AngleAxisRotatePoint(x_moving, m0, mm);
      for (int a = 0; a < 3; ++a) d[a] = mm[a] + nf[a];
      const T length = ceres::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
      for (int a = 0; a < 3; ++a) d[a] /= length;
    } else {
      for (int a = 0; a < 3; ++a) d[a] = nf[a];
    }
    T r = T(0);
    for (int a = 0; a < 3; ++a) {
      const T diff = (pm[a] + T(c_moving[a]) + x_moving[3 + a]) - (pf[a] + T(c_fixed[a]) + x_fixed[3 + a]);
      r += diff * d[a];
    }
    residual[0] = r;
    return true;
  }
};

// The increment x = [omega, t] about c as a rigid motion.
Eigen::Isometry3d increment(const double* x, const Eigen::Vector3d& c) {
  const Eigen::Vector3d omega(x[0], x[1], x[2]), t(x[3], x[4], x[5]);
  Eigen::Isometry3d D = Eigen::Isometry3d::Identity();
  const double angle = omega.norm();
  if (angle > 0) D.linear() = Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix();
  D.translation() = c + t - D.linear() * c;
  return D;
}

struct LinkedPair {
  std::size_t index;  // into the result's pairs
  int moving, fixed;
  const detail::IcpMatcher* matcher;
};

}  // namespace

void check_options(const JointAlignOptions& o) {
  check_options(o.correspondence);
  const auto finite = [](double v) { return std::isfinite(v); };
  require(finite(o.min_pair_overlap_fraction) && o.min_pair_overlap_fraction >= 0 && o.min_pair_overlap_fraction <= 1,
          "min_pair_overlap_fraction", "in [0, 1]", o.min_pair_overlap_fraction);
  require(o.max_iterations >= 1, "max_iterations", ">= 1", o.max_iterations);
  require(o.max_solver_iterations >= 1, "max_solver_iterations", ">= 1", o.max_solver_iterations);
  require(finite(o.rotation_tolerance_rad) && o.rotation_tolerance_rad > 0, "rotation_tolerance_rad",
          "a finite number > 0", o.rotation_tolerance_rad);
  require(finite(o.translation_tolerance_mm) && o.translation_tolerance_mm > 0, "translation_tolerance_mm",
          "a finite number > 0", o.translation_tolerance_mm);
  require(finite(o.objective_tolerance) && o.objective_tolerance > 0, "objective_tolerance", "a finite number > 0",
          o.objective_tolerance);
}

JointAlignResult refine_joint(const std::vector<const PointCloud*>& passes,
                              const std::vector<Eigen::Isometry3d>& first_from_pass, const JointAlignOptions& options) {
  const auto start = std::chrono::steady_clock::now();
  check_options(options);
  const std::size_t n = passes.size();
  if (n < 2) throw InvalidInput("recon::refine_joint: " + std::to_string(n) + " passes given; at least 2 are needed");
  if (first_from_pass.size() != n) {
    throw InvalidInput("recon::refine_joint: " + std::to_string(first_from_pass.size()) + " poses for " +
                       std::to_string(n) + " passes (one per pass)");
  }
  for (std::size_t k = 0; k < n; ++k) {
    if (!is_rigid(first_from_pass[k]))
      throw InvalidInput("recon::refine_joint: the pose of pass " + std::to_string(k + 1) + " is not a finite rigid motion");
    if (passes[k] == nullptr) throw InvalidInput("recon::refine_joint: pass " + std::to_string(k + 1) + " is null");
  }
  std::vector<Points3> unit_normals(n);
  std::vector<std::string> names(n);
  for (std::size_t k = 0; k < n; ++k) {
    names[k] = "pass " + std::to_string(k + 1);
    unit_normals[k] = detail::checked_unit_normals(*passes[k], "recon::refine_joint", names[k].c_str(), true);
  }

  JointAlignResult result;
  result.first_from_pass = first_from_pass;
  result.first_from_pass[0] = Eigen::Isometry3d::Identity();
  const IcpOptions& co = options.correspondence;
  const bool symmetric = co.symmetric_normals;

  // Every pair (moving j > fixed i): moving j's samples pair into fixed i under i^-1 j.
  std::vector<std::unique_ptr<detail::IcpMatcher>> matchers;
  for (int j = 1; j < static_cast<int>(n); ++j) {
    for (int i = 0; i < j; ++i) {
      JointPair pair;
      pair.moving = j;
      pair.fixed = i;
      result.pairs.push_back(pair);
      matchers.push_back(std::make_unique<detail::IcpMatcher>(*passes[j], unit_normals[j], *passes[i], unit_normals[i], co));
    }
  }
  const std::size_t n_pairs = result.pairs.size();
  std::vector<detail::IcpPairs> matched(n_pairs);
  // Each pair's robust scale never grows from one outer iteration to the next (as in refine_icp).
  std::vector<double> scale_cap(n_pairs, std::numeric_limits<double>::infinity());
  // Matches every pair under `poses` in parallel; each pair writes only its own entry.
  const auto match_all = [&](const std::vector<Eigen::Isometry3d>& poses, const std::vector<std::size_t>& which) {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, which.size(), 1), [&](const tbb::blocked_range<std::size_t>& r) {
      for (std::size_t w = r.begin(); w != r.end(); ++w) {
        const std::size_t e = which[w];
        const JointPair& pair = result.pairs[e];
        matchers[e]->match(poses[static_cast<std::size_t>(pair.fixed)].inverse() * poses[static_cast<std::size_t>(pair.moving)],
                           matched[e], scale_cap[e]);
      }
    });
    for (const std::size_t e : which) scale_cap[e] = matched[e].scale_mm;
  };
  std::vector<std::size_t> every(n_pairs);
  for (std::size_t e = 0; e < n_pairs; ++e) every[e] = e;
  match_all(result.first_from_pass, every);
  std::vector<LinkedPair> linked;
  for (std::size_t e = 0; e < n_pairs; ++e) {
    JointPair& pair = result.pairs[e];
    const detail::IcpPairs& m = matched[e];
    pair.overlap_before = static_cast<double>(m.n_pairs) / static_cast<double>(matchers[e]->n_samples());
    pair.rms_before_mm = m.rms_mm;
    pair.inliers_before = m.n_inliers;
    pair.linked = pair.overlap_before >= options.min_pair_overlap_fraction && m.n_inliers >= co.min_inliers;
    if (pair.linked) linked.push_back({e, pair.moving, pair.fixed, matchers[e].get()});
  }
  result.n_linked_pairs = static_cast<int>(linked.size());
  const auto finish = [&]() {
    std::vector<Eigen::Isometry3d> poses = result.first_from_pass;
    match_all(poses, every);
    for (std::size_t e = 0; e < n_pairs; ++e) {
      JointPair& pair = result.pairs[e];
      pair.overlap_after = static_cast<double>(matched[e].n_pairs) / static_cast<double>(matchers[e]->n_samples());
      pair.rms_after_mm = matched[e].rms_mm;
      pair.inliers_after = matched[e].n_inliers;
    }
    result.rotation_change_deg.assign(n, 0.0);
    result.centroid_change_mm.assign(n, 0.0);
    for (std::size_t k = 1; k < n; ++k) {
      const Eigen::Isometry3d D = result.first_from_pass[k] * first_from_pass[k].inverse();
      result.rotation_change_deg[k] = Eigen::AngleAxisd(D.linear()).angle() * 180.0 / kPi;
      const Eigen::Vector3d c = passes[k]->P.colwise().mean().transpose();
      result.centroid_change_mm[k] = (result.first_from_pass[k] * c - first_from_pass[k] * c).norm();
    }
    result.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  };

  // Every pass must be linked to pass 1 through linked pairs (else its pose has no gauge).
  {
    std::vector<int> component(n);
    for (std::size_t k = 0; k < n; ++k) component[k] = static_cast<int>(k);
    const auto root = [&](int k) {
      while (component[static_cast<std::size_t>(k)] != k) k = component[static_cast<std::size_t>(k)];
      return k;
    };
    for (const LinkedPair& l : linked) {
      const int a = root(l.moving), b = root(l.fixed);
      component[static_cast<std::size_t>(std::max(a, b))] = std::min(a, b);
    }
    std::string unlinked;
    for (std::size_t k = 1; k < n; ++k)
      if (root(static_cast<int>(k)) != 0) unlinked += (unlinked.empty() ? "" : ", ") + names[k];
    if (!unlinked.empty()) {
      result.diagnostics.push_back(
          {"recon.joint.unlinked", unlinked + " not linked to pass 1 through pairs overlapping by at least " +
                                       number(options.min_pair_overlap_fraction) + " with " +
                                       std::to_string(co.min_inliers) + " inliers at the starting poses"});
      finish();
      return result;
    }
  }

  // Centroids of the passes in the frame of pass 1 (the increments' centres), fixed for a solve.
  std::vector<Eigen::Vector3d> centroid_local(n);
  for (std::size_t k = 0; k < n; ++k) centroid_local[k] = passes[k]->P.colwise().mean().transpose();
  const double k_loss = matchers.front()->loss_k();
  std::vector<Eigen::Isometry3d> poses = result.first_from_pass;
  std::vector<std::size_t> linked_index;
  for (const LinkedPair& l : linked) linked_index.push_back(l.index);
  bool converged = false;
  double previous_cost = -1;
  std::string last_step;
  for (int it = 0; it < options.max_iterations; ++it) {
    if (it > 0) match_all(poses, linked_index);
    std::vector<Eigen::Vector3d> c(n);
    for (std::size_t k = 0; k < n; ++k) c[k] = poses[k] * centroid_local[k];
    std::vector<std::array<double, 6>> x(n);
    for (auto& xk : x) xk.fill(0.0);
    ceres::Problem::Options po;
    po.loss_function_ownership = ceres::TAKE_OWNERSHIP;
    po.cost_function_ownership = ceres::TAKE_OWNERSHIP;
    ceres::Problem problem(po);
    for (std::size_t k = 0; k < n; ++k) problem.AddParameterBlock(x[k].data(), 6);
    problem.SetParameterBlockConstant(x[0].data());  // the gauge: pass 1 is the frame
    std::int64_t n_residuals = 0;
    for (const LinkedPair& l : linked) {
      const detail::IcpPairs& m = matched[l.index];
      const std::size_t i = static_cast<std::size_t>(l.fixed), j = static_cast<std::size_t>(l.moving);
      // The pair's own robust scale (MAD of its residuals, as refine_icp): overlaps of different
      // quality keep their own inlier band.
      const double a = k_loss * m.scale_mm;
      ceres::LossFunction* loss = nullptr;
      if (co.loss == IcpLoss::Huber) loss = new ceres::HuberLoss(a);
      else if (co.loss == IcpLoss::Tukey) loss = new ceres::TukeyLoss(a);
      std::int64_t added = 0;
      for (std::size_t s = 0; s < m.r.size(); ++s) {
        if (m.w[s] == 0) continue;  // gated out, trimmed, or beyond Tukey's band
        auto* f = new PairResidual;
        f->p = poses[j] * Eigen::Vector3d(passes[j]->P.row(m.moving_row[s]).transpose());
        f->m = poses[j].linear() * Eigen::Vector3d(unit_normals[j].row(m.moving_row[s]).transpose());
        f->q = poses[i] * Eigen::Vector3d(passes[i]->P.row(m.fixed_row[s]).transpose());
        f->n = poses[i].linear() * Eigen::Vector3d(unit_normals[i].row(m.fixed_row[s]).transpose());
        f->c_moving = c[j];
        f->c_fixed = c[i];
        // Symmetric only where refine_icp would be (normals agreeing within 90 degrees).
        f->symmetric = symmetric && f->m.dot(f->n) > 0;
        problem.AddResidualBlock(new ceres::AutoDiffCostFunction<PairResidual, 1, 6, 6>(f), loss,
                                 x[j].data(), x[i].data());
        ++added;
      }
      if (added == 0) delete loss;
      n_residuals += added;
    }
    ceres::Solver::Options so;
    // Few unknowns (6 per pass), many residuals with 12 non-zero Jacobian entries each.
    so.linear_solver_type = ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE) ||
                                    ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::EIGEN_SPARSE)
                                ? ceres::SPARSE_NORMAL_CHOLESKY
                                : ceres::DENSE_QR;
    if (ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE))
      so.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
    else if (ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::EIGEN_SPARSE))
      so.sparse_linear_algebra_library_type = ceres::EIGEN_SPARSE;
    so.num_threads = 1;  // deterministic whatever the thread count
    so.max_num_iterations = options.max_solver_iterations;
    so.function_tolerance = 1e-12;
    so.gradient_tolerance = 1e-14;
    so.parameter_tolerance = 1e-12;
    so.logging_type = ceres::SILENT;
    ceres::Solver::Summary summary;
    ceres::Solve(so, &problem, &summary);
    result.iterations = it + 1;
    result.n_residuals = n_residuals;
    if (summary.termination_type == ceres::FAILURE || !std::isfinite(summary.final_cost)) {
      result.diagnostics.push_back({"recon.joint.solver", "outer iteration " + std::to_string(it + 1) +
                                                              ": Ceres failed: " + summary.message});
      result.first_from_pass = first_from_pass;
      finish();
      return result;
    }
    if (it == 0) result.objective_before = summary.initial_cost;
    result.objective_after = summary.final_cost;
    double max_angle = 0, max_move = 0;
    for (std::size_t k = 1; k < n; ++k) {
      const Eigen::Isometry3d D = increment(x[k].data(), c[k]);
      poses[k] = D * poses[k];
      poses[k].linear() = Eigen::Quaterniond(poses[k].linear()).normalized().toRotationMatrix();
      max_angle = std::max(max_angle, Eigen::Vector3d(x[k][0], x[k][1], x[k][2]).norm());
      max_move = std::max(max_move, Eigen::Vector3d(x[k][3], x[k][4], x[k][5]).norm());
    }
    last_step = number(max_angle) + " rad and " + number(max_move) + " mm";
    // The objective at the start of this solve (correspondences found again at the poses the
    // previous one reached) against the previous solve's: once re-matching no longer lowers it
    // by a relative objective_tolerance, more outer iterations only trade one equivalent set of
    // pairs for another.
    const double cost_now = summary.initial_cost;
    const bool small_step = max_angle < options.rotation_tolerance_rad && max_move < options.translation_tolerance_mm;
    const bool stalled = previous_cost >= 0 && previous_cost - cost_now <= options.objective_tolerance * previous_cost;
    previous_cost = cost_now;
    if (small_step || stalled) {
      converged = true;
      break;
    }
  }
  if (!converged) {
    result.diagnostics.push_back({"recon.joint.not_converged", "no convergence in max_iterations " +
                                                                   std::to_string(options.max_iterations) +
                                                                   ": the last outer iteration moved a pass by up to " +
                                                                   last_step});
    finish();
    return result;
  }
  result.first_from_pass = poses;
  result.converged = true;
  finish();
  return result;
}

}  // namespace osteon::recon
