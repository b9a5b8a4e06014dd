// osteon::recon: rigid alignment of scan passes from homologous landmarks (issue 4, stage 2).
//
// Given the same anatomical landmarks picked in two frames (two scan passes, or a pass and a
// reference mesh), the rigid motion that maps one set onto the other in the least-squares sense
// (Umeyama 1991, without scale, det R = +1) and the residual of every landmark.
// docs/recon.md describes the numbers and their units.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <string>
#include <vector>

#include "osteon/core/diagnostic.h"
#include "osteon/core/landmarks.h"
#include "osteon/core/mesh.h"

namespace osteon::recon {

/// The rigid transform T minimising sum_i |T moving_i - fixed_i|^2 over rotations (det +1) and
/// translations: Umeyama 1991 without scale (Eigen::umeyama). Rows correspond.
/// @param moving #n×3 [mm], n >= 3
/// @param fixed  #n×3 [mm]
/// Throws InvalidInput for different row counts, fewer than 3 rows or non-finite coordinates.
/// No degeneracy check: see align_landmarks for collinear points.
Eigen::Isometry3d rigid_from_correspondences(const Eigen::Ref<const Points3>& moving,
                                             const Eigen::Ref<const Points3>& fixed);

struct LandmarkAlignOptions {
  /// The matched landmarks of each set must not all lie within this distance of one line [mm]
  /// (the rotation about that line would be undetermined, or decided by noise); > 0.
  double min_distance_from_line_mm = 1.0;
};

struct LandmarkAlignResult {
  /// Maps the moving frame onto the fixed frame: x_fixed = fixed_from_moving * x_moving.
  Eigen::Isometry3d fixed_from_moving = Eigen::Isometry3d::Identity();
  std::vector<std::string> names;  ///< the landmarks used (in both sets), in the moving set's order
  /// #names: |fixed_from_moving * moving_i - fixed_i| per landmark [mm].
  Eigen::VectorXd residuals_mm;
  double rms_mm = 0;  ///< sqrt(mean of residual^2) [mm]
  double max_mm = 0;  ///< largest residual [mm]
  std::vector<std::string> only_in_moving, only_in_fixed;  ///< names without a partner (unused)
  Diagnostics diagnostics;  ///< "recon.align.unmatched_landmarks" when some names have no partner
};

/// Matches two landmark sets by name and aligns them (rigid_from_correspondences).
/// `moving_name` and `fixed_name` (e.g. the file paths) name the sets in messages.
/// Throws InvalidInput naming both sets when fewer than 3 names are common (listing them), and
/// naming the set when its matched landmarks are (nearly) collinear or a set's shape is wrong.
LandmarkAlignResult align_landmarks(const LandmarkSet& moving, const LandmarkSet& fixed,
                                    const LandmarkAlignOptions& options = {},
                                    const std::string& moving_name = "moving landmarks",
                                    const std::string& fixed_name = "fixed landmarks");

/// The same from two landmark CSV files (osteon/core/landmarks.h; FileError naming the file and
/// line for a bad row or a repeated name).
LandmarkAlignResult align_landmark_files(const std::string& moving_csv, const std::string& fixed_csv,
                                         const LandmarkAlignOptions& options = {});

}  // namespace osteon::recon
