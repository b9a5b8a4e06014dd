// osteon::recon: joint refinement of the poses of three or more scan passes (issue 4, stage 2).
//
// Pairwise ICP puts every pass into the frame of pass 1 one pair at a time, so that each pose
// ignores the overlaps it was not aligned on, and errors add up along a chain of passes. This
// refines all poses together (a pose graph, Pulli 1999; Neugebauer 1997): the point-to-plane
// correspondences of every overlapping pair of passes (the pairs refine_icp would use: same
// gates, trimming and robust loss), pass 1 held fixed (the gauge), solved by Ceres
// (Levenberg-Marquardt, one angle-axis increment and one translation per pass), with the
// correspondences found again at the new poses for a few outer iterations.
// docs/recon.md, "Joint refinement of several passes", describes every option and number.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <cstdint>
#include <vector>

#include "osteon/core/diagnostic.h"
#include "osteon/core/mesh.h"
#include "osteon/recon/icp.h"

namespace osteon::recon {

struct JointAlignOptions {
  /// The correspondence rules of every pair (distance, tangential and normal gates, trimming,
  /// loss, robust scale, moving_step, min_inliers); the pipeline copies its icp_options here.
  /// Its tolerances and iteration cap are not used (see below).
  IcpOptions correspondence;
  /// Two passes are linked (their overlap enters the objective) when at least this share of the
  /// later pass's samples have a correspondence in the earlier one at the starting poses, and
  /// at least correspondence.min_inliers of them are inliers; in [0, 1].
  double min_pair_overlap_fraction = 0.05;
  /// Outer iterations (correspondences found again, then a Ceres solve); >= 1.
  int max_iterations = 10;
  /// Levenberg-Marquardt iterations of each Ceres solve; >= 1.
  int max_solver_iterations = 10;
  /// Stop (converged) when an outer iteration changes no pass by more than these (rotation,
  /// and displacement of the pass's centroid) [rad], [mm], or when it lowers the robust
  /// objective by less than objective_tolerance relative to its value (the correspondences
  /// then flip between nearly equivalent sets: the data cannot tell the poses apart more
  /// finely); all > 0.
  double rotation_tolerance_rad = 1e-6;
  double translation_tolerance_mm = 1e-5;
  double objective_tolerance = 1e-6;
};

/// Throws InvalidInput naming the first option out of range.
void check_options(const JointAlignOptions& options);

/// One pair of passes, before and after the joint refinement.
struct JointPair {
  int moving = 0, fixed = 0;  ///< 0-based pass indices, moving > fixed (moving's samples pair into fixed)
  bool linked = false;        ///< its overlap entered the objective
  // At the starting poses, and at the refined ones (pairs recomputed there).
  double overlap_before = 0, overlap_after = 0;  ///< share of moving's samples with a correspondence
  double rms_before_mm = 0, rms_after_mm = 0;    ///< RMS point-to-plane residual over the inliers [mm]
  std::int64_t inliers_before = 0, inliers_after = 0;
};

struct JointAlignResult {
  /// x_pass1 = first_from_pass[k] * x_pass_k; [0] is the identity. The starting poses when
  /// converged is false.
  std::vector<Eigen::Isometry3d> first_from_pass;
  /// Per pass: how far the refinement moved it from its starting pose: rotation [deg] and the
  /// displacement of its centroid [mm] (0 for pass 1).
  std::vector<double> rotation_change_deg, centroid_change_mm;
  std::vector<JointPair> pairs;  ///< every pair (moving > fixed) in order (1,0), (2,0), (2,1), ...
  int n_linked_pairs = 0;
  int iterations = 0;            ///< outer iterations run
  std::int64_t n_residuals = 0;  ///< correspondences in the last solve
  double objective_before = 0, objective_after = 0;  ///< robust objective (Ceres cost) of the first and last solve
  bool converged = false;
  double time_s = 0;  ///< wall clock [s] (the only non-deterministic field)
  /// Failures (poses left at the start): "recon.joint.unlinked" (a pass overlaps no other
  /// enough to be linked to pass 1), "recon.joint.not_converged", "recon.joint.solver" (Ceres
  /// failed).
  Diagnostics diagnostics;
};

/// Refines the poses of `passes` (each in its own frame, with normals) jointly, from
/// `first_from_pass` (one per pass, [0] the identity; e.g. the pairwise ICP poses).
/// Throws InvalidInput for fewer than 2 passes, a pose count that differs, a pose that is not
/// rigid, a pass failing refine_icp's input checks, or bad options. Deterministic: same input,
/// same result whatever the thread count (the pairs are matched in parallel, each into its own
/// array; Ceres runs on one thread).
JointAlignResult refine_joint(const std::vector<const PointCloud*>& passes,
                              const std::vector<Eigen::Isometry3d>& first_from_pass,
                              const JointAlignOptions& options = {});

}  // namespace osteon::recon
